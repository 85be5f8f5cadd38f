// Uploading a scene to the device (device_scene.h).
#include "core/cuda_check.h"
#include "march/device_scene.h"

#include <cstdio>
#include <stdexcept>

namespace vdbm {

namespace {

/// Whether the current device allocates in stream order (cudaMallocAsync).
bool hasMemoryPools()
{
    int device = 0, pools = 0;
    if (cudaGetDevice(&device) != cudaSuccess ||
        cudaDeviceGetAttribute(&pools, cudaDevAttrMemoryPoolsSupported, device) != cudaSuccess) {
        cudaGetLastError();
        return false;
    }
    return pools != 0;
}

}  // namespace

template <class T>
void DeviceArray<T>::allocate(size_t count, const char* what, cudaStream_t stream)
{
    mCount = count;
    mStream = stream;
    if (count == 0) return;
    // cudaMalloc and cudaFree may wait for the device's other work; allocations in stream order
    // let an upload and a render beside it each go on.
    mPooled = hasMemoryPools();
    void* p = nullptr;
    const cudaError_t err = mPooled ? cudaMallocAsync(&p, count * sizeof(T), stream)
                                    : cudaMalloc(&p, count * sizeof(T));
    if (err == cudaErrorMemoryAllocation) {
        cudaGetLastError();
        mCount = 0;
        char buf[160];
        std::snprintf(buf, sizeof buf, "CUDA: out of device memory allocating %.1f MiB for %s",
                      double(count * sizeof(T)) / (1 << 20), what);
        throw std::runtime_error(buf);
    }
    VDBM_CUDA_CHECK(err);
    mPtr = static_cast<T*>(p);
}

template <class T>
void DeviceArray<T>::release()
{
    if (mPtr) mPooled ? cudaFreeAsync(mPtr, mStream) : cudaFree(mPtr);
    mPtr = nullptr;
    mCount = 0;
}

template <class T>
void DeviceArray<T>::assign(size_t count, const T* host, const char* what, cudaStream_t stream)
{
    release();
    allocate(count, what, stream);
    if (count)
        VDBM_CUDA_CHECK(
            cudaMemcpyAsync(mPtr, host, count * sizeof(T), cudaMemcpyHostToDevice, stream));
}

template class DeviceArray<char>;
template class DeviceArray<float>;
template class DeviceArray<float4>;
template class DeviceArray<int32_t>;
template class DeviceArray<uint32_t>;
template class DeviceArray<unsigned long long>;
template class DeviceArray<Light>;
template class DeviceArray<FieldLeaf>;
template class DeviceArray<BlackbodyEntry>;
template class DeviceArray<Vec3>;
template class DeviceArray<GridField>;
template class DeviceArray<BvhNode>;

UploadStream::UploadStream()
{
    VDBM_CUDA_CHECK(cudaStreamCreateWithFlags(&mStream, cudaStreamNonBlocking));
}

UploadStream::~UploadStream()
{
    cudaStreamSynchronize(mStream);
    cudaStreamDestroy(mStream);
}

void DeviceGrid::upload(const GridField& host, const std::string& what, cudaStream_t stream)
{
    view = host;
    // The grid buffer only where there is no brick table: samples read the bricks, and only the
    // tree path (BrickTable's fallback) reads the tree. deviceBytes (density/grid.h) counts it so.
    const BrickTable& t = host.bricks;
    const bool table = t.cells != nullptr;
    mBuffer.assign(table ? 0 : size_t(host.grid->gridSize()),
                   reinterpret_cast<const char*>(host.grid), what.c_str(), stream);
    const MajorantGrid& m = host.majorants;
    mMajorants.assign(m.values ? size_t(m.n[0]) * m.n[1] * m.n[2] : 0, m.values,
                      (what + "'s majorant cells").c_str(), stream);
    mBrickCells.assign(table ? size_t(t.n[0]) * t.n[1] * t.n[2] : 0, t.cells,
                       (what + "'s brick table").c_str(), stream);
    mBricks.assign(table ? size_t(t.brickCount) * BrickTable::kVoxels : 0, t.bricks,
                   (what + "'s bricks").c_str(), stream);
    mTiles.assign(table ? size_t(t.tileCount) : 0, t.tiles, (what + "'s tile values").c_str(),
                  stream);
    view.grid = table ? nullptr : reinterpret_cast<const nanovdb::FloatGrid*>(mBuffer.get());
    view.majorants.values = m.values ? mMajorants.get() : nullptr;
    view.bricks.cells = table ? mBrickCells.get() : nullptr;
    view.bricks.bricks = mBricks.get();
    view.bricks.tiles = mTiles.get();
}

uint64_t DeviceGrid::bytes() const
{
    return mBuffer.bytes() + mMajorants.bytes() + mBrickCells.bytes() + mBricks.bytes() +
           mTiles.bytes();
}

DeviceScene::DeviceScene(const DensitySpec& density, const RenderJob& job)
    : grid(density.grid), bounds(density.bounds)
{
    const cudaStream_t s = mStream.get();
    mLights.assign(job.lights.size(), job.lights.data(), "the lights", s);
    const EmitterSpec& e = job.emitter;
    if (e.map != EmissionMap::Uniform && !e.source.hasGrid)
        mEmissionField.assign(1, &e.source.field, "the emission field", s);
    if (e.map != EmissionMap::Uniform && e.source.hasGrid) {
        mEmissionGrid.upload(e.source.grid, "the emission grid", s);
        mEmissionGridView.assign(1, &mEmissionGrid.view, "the emission grid", s);
    }
    mBlackbody.assign(e.blackbody.size(), e.blackbody.data(), "the blackbody table", s);
    const EnvironmentSpec& env = job.environment;
    mEnvironmentTexels.assign(env.texels.size(), env.texels.data(), "the environment map", s);
    mEnvironmentRows.assign(env.rowCdf.size(), env.rowCdf.data(), "the environment map's rows", s);
    mEnvironmentColumns.assign(env.columnCdf.size(), env.columnCdf.data(),
                               "the environment map's columns", s);
    if (density.hasGrid) {
        mGrid.upload(density.grid, "the grid", s);
        grid = mGrid.view;
    }
    if (density.hasBounds) {
        // A bounding mesh's BVH: nodes, triangles in leaf order, their ids.
        const MeshBoundsView& b = density.bounds;
        mNodes.assign(b.nodeCount, b.nodes, "the mesh BVH", s);
        mVerts.assign(9 * size_t(b.triCount), b.verts, "the mesh triangles", s);
        mTriIds.assign(b.triCount, b.triIds, "the mesh triangle ids", s);
        bounds.nodes = mNodes.get();
        bounds.verts = mVerts.get();
        bounds.triIds = mTriIds.get();
    }
    // The host's buffers may go once the copies have ended; the render reads the scene in
    // another stream.
    VDBM_CUDA_CHECK(cudaStreamSynchronize(s));
}

uint64_t DeviceScene::bytes() const
{
    return mLights.bytes() + mEmissionField.bytes() + mEmissionGrid.bytes() +
           mEmissionGridView.bytes() + mBlackbody.bytes() + mEnvironmentTexels.bytes() +
           mEnvironmentRows.bytes() + mEnvironmentColumns.bytes() + mGrid.bytes() + mNodes.bytes() +
           mVerts.bytes() + mTriIds.bytes();
}

Emitter DeviceScene::emitter(const Emitter& host) const
{
    Emitter e = host;
    e.field = mEmissionField.get();
    e.grid = mEmissionGridView.get();
    e.blackbody = mBlackbody.get();
    return e;
}

Environment DeviceScene::environment(const Environment& host) const
{
    Environment e = host;
    e.map.texels = mEnvironmentTexels.get();
    e.map.rowCdf = mEnvironmentRows.get();
    e.map.columnCdf = mEnvironmentColumns.get();
    return e;
}

}  // namespace vdbm
