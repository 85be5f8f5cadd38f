// One frame of the render command, in the phases a run over MPI ranks also takes: its outputs
// checked, its scene loaded and prepared, its image written; and a sequence's frames.
#pragma once

#include "cli/outputs.h"
#include "cli/run.h"

#include <exception>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vdbm {

/// Prints a file's warnings on stderr unless quiet.
void printWarnings(const std::string& file, const std::vector<std::string>& warnings, bool quiet);

/// Adds a frame's outputs (o.output, o.png, o.statsJson) to `outputs`, each checked before any
/// work (OutputError naming it).
void addFrameOutputs(OutputFiles& outputs, const RenderOptions& o);

/// The scene of one frame, loaded (its load time in `times`), its warnings said and prepared
/// to render (prepareScene); grid files' frame patterns filled with `frame` (>= 0).
Scene loadFrame(const RenderOptions& o, int frame, RunTimes& times);

/// Writes a rendered frame's outputs and publishes them together, then says what was written
/// unless quiet. `extraStats` (a JSON object's text, or empty) joins the --stats-json keys.
void publishFrame(OutputFiles& outputs, const RenderOptions& o, const Scene& scene,
                  const Image& image, const RenderStats& stats, RunTimes& times,
                  const std::string& extraStats = {});

/// A frame made ready to render: its outputs checked, its scene loaded and prepared
/// (loadFrame); or the error that stopped it, kept for renderPreparedFrame to throw.
struct PreparedFrame {
    RenderOptions options;
    int frame = -1;
    std::unique_ptr<OutputFiles> outputs;
    std::optional<Scene> scene;
    RunTimes times;
    std::exception_ptr error;
};

/// Checks a frame's outputs and loads its scene; never throws. A sequence prepares the next
/// frame on a thread of its own while the current one renders.
PreparedFrame prepareFrame(const RenderOptions& o, int frame = -1);

/// Renders a prepared frame into its outputs (throws the error that stopped its preparation).
/// `progress`, where given, takes the frame's finished fraction instead of a progress bar of
/// its own.
void renderPreparedFrame(PreparedFrame& prepared, const ProgressFn& progress = {});

/// Renders one frame into its outputs: prepareFrame, then renderPreparedFrame.
void renderFrame(const RenderOptions& o, int frame = -1, const ProgressFn& progress = {});

/// A sequence's frames: first to last (inclusive) every step.
struct FrameRange {
    int first = 0, last = 0, step = 1;
    int count() const { return (last - first) / step + 1; }
    int frame(int index) const { return first + index * step; }
};

/// "A", "A-B" or "A-B:STEP" (frames >= 0, A <= B, STEP >= 1); throws std::invalid_argument.
FrameRange parseFrames(const std::string& text);

/// Checks a sequence's options (frame patterns where they are needed) and returns its frames;
/// throws std::invalid_argument.
FrameRange sequenceFrames(const RenderOptions& o);

/// The options of one frame of a sequence: every frame pattern filled, quiet.
RenderOptions frameOptions(const RenderOptions& o, int frame);

/// Whether a frame's outputs are all there and whole (EXRs are written whole or not at all;
/// one that cannot be read is rendered again).
bool frameComplete(const RenderOptions& o);

}  // namespace vdbm
