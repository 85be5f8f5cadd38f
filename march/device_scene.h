// The CUDA backend's copy of a scene in device memory: lights, the emitter's field and table, the
// environment map and its sampling tables, the grid's majorant cells, its brick table (or its
// NanoVDB buffer where it has none) and a bounding mesh's BVH, uploaded at the render or ahead of
// it (uploadCuda). Host code only (no kernels); .cu files include it.
#pragma once

#include "march/render.h"

#include <cuda_runtime.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace vdbm {

/// Device memory owned for the length of one render or upload, allocated and freed in the order
/// of `stream` (the legacy default stream unless given; cudaMalloc where the device has no
/// memory pools). Out of memory throws std::runtime_error naming what was being allocated and
/// its size.
template <class T>
class DeviceArray {
public:
    DeviceArray() = default;
    DeviceArray(size_t count, const char* what, cudaStream_t stream = nullptr)
    {
        allocate(count, what, stream);
    }
    ~DeviceArray() { release(); }
    DeviceArray(const DeviceArray&) = delete;
    DeviceArray& operator=(const DeviceArray&) = delete;

    /// Holds `count` values copied from `host` instead (none when count is 0), in the order of
    /// `stream`: the copy has ended once the stream is synchronized.
    void assign(size_t count, const T* host, const char* what, cudaStream_t stream);
    T* get() const { return mPtr; }
    size_t count() const { return mCount; }
    uint64_t bytes() const { return uint64_t(mCount) * sizeof(T); }

private:
    void allocate(size_t count, const char* what, cudaStream_t stream);
    void release();
    T* mPtr = nullptr;
    size_t mCount = 0;
    cudaStream_t mStream = nullptr;
    bool mPooled = false;  ///< allocated by cudaMallocAsync
};

/// A stream that does not synchronize with the legacy default stream, where the render's kernels
/// run: an upload in it and a render beside it overlap. Synchronized and destroyed with it.
class UploadStream {
public:
    UploadStream();
    ~UploadStream();
    UploadStream(const UploadStream&) = delete;
    UploadStream& operator=(const UploadStream&) = delete;
    cudaStream_t get() const { return mStream; }

private:
    cudaStream_t mStream = nullptr;
};

/// A grid on the device: its majorant cells and brick table (or its NanoVDB buffer where it has
/// none). `view` is the host's GridField with its pointers replaced by the device copies.
class DeviceGrid {
public:
    /// Uploads `host` in `stream`'s order; `what` names the grid in out-of-memory errors ("the
    /// grid").
    void upload(const GridField& host, const std::string& what, cudaStream_t stream);
    uint64_t bytes() const;
    GridField view;

private:
    DeviceArray<char> mBuffer;
    DeviceArray<float> mMajorants;
    DeviceArray<int32_t> mBrickCells;
    DeviceArray<float> mBricks, mTiles;
};

/// A scene's density, lights and emitter on the device: `grid` and `bounds` are the host views
/// with their pointers replaced by device copies, ready for dispatchField. Uploaded in a stream
/// of its own (UploadStream), whole when the constructor returns.
class DeviceScene {
public:
    DeviceScene(const DensitySpec& density, const RenderJob& job);

    GridField grid;
    MeshBoundsView bounds;
    const Light* lights() const { return mLights.get(); }
    /// The job's emitter view (makeSceneView's) with its field, grid and table in device memory.
    Emitter emitter(const Emitter& host) const;
    /// The job's environment view with its map's texels and tables in device memory.
    Environment environment(const Environment& host) const;
    /// Device memory the scene holds.
    uint64_t bytes() const;

private:
    UploadStream mStream;  // first: the arrays are freed in its order before it is destroyed
    DeviceArray<Light> mLights;
    DeviceArray<FieldLeaf> mEmissionField;
    DeviceGrid mEmissionGrid;
    DeviceArray<GridField> mEmissionGridView;
    DeviceArray<BlackbodyEntry> mBlackbody;
    DeviceArray<Vec3> mEnvironmentTexels;
    DeviceArray<float> mEnvironmentRows, mEnvironmentColumns;
    DeviceGrid mGrid;
    DeviceArray<BvhNode> mNodes;
    DeviceArray<float> mVerts;
    DeviceArray<uint32_t> mTriIds;
};

}  // namespace vdbm
