// The frame's copy back through page-locked slots (frame_stage.h).
#include "core/cuda_check.h"
#include "march/frame_stage.h"
#include "march/render.h"

#include <algorithm>
#include <mutex>

namespace vdbm {

namespace {

/// Pieces of at least this many bytes: a frame of up to 4 MiB (480x270 is 2.07 MB) comes back
/// in one piece, larger ones in four or more (docs/design.md, "Decisions").
constexpr size_t kMinPiece = size_t(4) << 20;

/// The frame's way back to the host. A copy into pageable memory (an Image's vector) runs at a
/// fraction of the link's rate, so the frame comes back through a ring of page-locked slots
/// kept for the process (32 MiB, whatever the frame's size): while the link fills one slot,
/// every core copies the one before it into the Image. Where page-locked memory cannot be had,
/// the plain copy.
class FrameStage {
public:
    static FrameStage& get()
    {
        static FrameStage* stage = new FrameStage;  // kept to the process's end, never freed
        return *stage;
    }

    void copy(float* host, const void* device, size_t bytes)
    {
        std::lock_guard<std::mutex> lock(mMutex);
        if (!ready()) {
            VDBM_CUDA_CHECK(cudaMemcpy(host, device, bytes, cudaMemcpyDeviceToHost));
            return;
        }
        // At least kSlots pieces where each is still kMinPiece long, so that the link and the
        // cores overlap; whole float4s each.
        const size_t share = std::max((bytes + kSlots - 1) / kSlots, kMinPiece);
        const size_t piece = std::min(kSlotBytes, (share + 15) / 16 * 16);
        const size_t pieces = (bytes + piece - 1) / piece;
        const auto length = [&](size_t k) { return std::min(piece, bytes - k * piece); };
        const auto issue = [&](size_t k) {
            const int slot = int(k % kSlots);
            VDBM_CUDA_CHECK(cudaMemcpyAsync(mSlots[slot],
                                            static_cast<const char*>(device) + k * piece, length(k),
                                            cudaMemcpyDeviceToHost, 0));
            VDBM_CUDA_CHECK(cudaEventRecord(mDone[slot], 0));
        };
        for (size_t k = 0; k < std::min(pieces, size_t(kSlots)); ++k) issue(k);
        for (size_t k = 0; k < pieces; ++k) {
            const int slot = int(k % kSlots);
            VDBM_CUDA_CHECK(cudaEventSynchronize(mDone[slot]));
            copyWithAllCores(host + k * piece / sizeof(float), mSlots[slot],
                             length(k) / sizeof(float));
            if (k + kSlots < pieces) issue(k + kSlots);
        }
    }

private:
    static constexpr int kSlots = 4;
    static constexpr size_t kSlotBytes = size_t(8) << 20;

    /// The slots and their events, made on first use; false (and the plain copy) if they
    /// cannot be.
    bool ready()
    {
        if (mTried) return mSlots[0] != nullptr;
        mTried = true;
        float* slots = nullptr;
        if (cudaMallocHost(&slots, kSlots * kSlotBytes) != cudaSuccess) {
            cudaGetLastError();
            return false;
        }
        for (int i = 0; i < kSlots; ++i) {
            if (cudaEventCreateWithFlags(&mDone[i], cudaEventDisableTiming) != cudaSuccess) {
                cudaGetLastError();
                for (int j = 0; j < i; ++j) cudaEventDestroy(mDone[j]);
                cudaFreeHost(slots);
                return false;
            }
            mSlots[i] = slots + i * (kSlotBytes / sizeof(float));
        }
        return true;
    }

    std::mutex mMutex;
    bool mTried = false;
    float* mSlots[kSlots] = {};
    cudaEvent_t mDone[kSlots] = {};
};

}  // namespace

void copyFrameToHost(float* host, const void* device, size_t bytes)
{
    FrameStage::get().copy(host, device, bytes);
}

}  // namespace vdbm
