// The CUDA backend's copy of a scene in device memory: lights, the emitter's field and table, the
// environment map and its sampling tables,
// the grid's majorant cells, its brick table (or its NanoVDB buffer where it has none) and a
// bounding mesh's BVH, uploaded once per render. Host code only (no kernels); .cu files include it.
#pragma once

#include "march/render.h"

#include <cuda_runtime.h>

#include <cstddef>
#include <string>

namespace vdbm {

/// Device memory owned for the length of one render. Out of memory throws std::runtime_error
/// naming what was being allocated and its size.
template <class T>
class DeviceArray {
public:
    DeviceArray() = default;
    DeviceArray(size_t count, const char* what) { allocate(count, what); }
    ~DeviceArray() { release(); }
    DeviceArray(const DeviceArray&) = delete;
    DeviceArray& operator=(const DeviceArray&) = delete;

    /// Holds `count` values copied from `host` instead (none when count is 0).
    void assign(size_t count, const T* host, const char* what);
    T* get() const { return mPtr; }
    size_t count() const { return mCount; }

private:
    void allocate(size_t count, const char* what);
    void release();
    T* mPtr = nullptr;
    size_t mCount = 0;
};

/// A grid on the device: its majorant cells and brick table (or its NanoVDB buffer where it has
/// none). `view` is the host's GridField with its pointers replaced by the device copies.
class DeviceGrid {
public:
    /// Uploads `host`; `what` names the grid in out-of-memory errors ("the grid").
    void upload(const GridField& host, const std::string& what);
    GridField view;

private:
    DeviceArray<char> mBuffer;
    DeviceArray<float> mMajorants;
    DeviceArray<int32_t> mBrickCells;
    DeviceArray<float> mBricks, mTiles;
};

/// A scene's density, lights and emitter on the device: `grid` and `bounds` are the host views
/// with their pointers replaced by device copies, ready for dispatchField.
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

private:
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
