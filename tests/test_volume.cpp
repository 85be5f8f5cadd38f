// Grid files: rendering grids against procedural fields and closed forms, empty-space skipping,
// conversion, and every kind of bad input (each with its own message, no crash, no output).
#include "cli/scene.h"
#include "core/blackbody.h"
#include "core/huge_pages.h"
#include "march/render.h"
#include "mesh/mesh.h"
#include "test_util.h"
#include "volume/volume.h"

#include <gtest/gtest.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <type_traits>
#include <vector>

namespace vdbm {
namespace {

namespace fs = std::filesystem;

/// Whether two marches summed the same radiance and transmittance, bit for bit.
::testing::AssertionResult sameLight(const RaySample& a, const RaySample& b)
{
    for (int c = 0; c < 3; ++c) {
        if (a.radiance[c] != b.radiance[c])
            return ::testing::AssertionFailure()
                   << "radiance[" << c << "] " << a.radiance[c] << " vs " << b.radiance[c];
        if (a.transmittance[c] != b.transmittance[c])
            return ::testing::AssertionFailure()
                   << "transmittance[" << c << "] " << a.transmittance[c] << " vs "
                   << b.transmittance[c];
    }
    return ::testing::AssertionSuccess();
}

class Volume : public ::testing::Test {
protected:
    static void SetUpTestSuite() { openvdb::initialize(); }
    void SetUp() override
    {
        dir = fs::temp_directory_path() /
              ("vdbmarch-volume-" + std::to_string(::getpid()) + "-" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    std::string path(const std::string& name) const { return (dir / name).string(); }

    static void write(const std::string& file, openvdb::GridPtrVec grids)
    {
        openvdb::io::File f(file);
        f.write(grids);
        f.close();
    }

    /// A grid with value `v` on the voxels of [lo, hi] (inclusive), a `voxel`-sized linear map.
    static openvdb::FloatGrid::Ptr boxGrid(int lo, int hi, float v, double voxel = 0.1)
    {
        auto g = openvdb::FloatGrid::create(0.0f);
        g->fill(openvdb::CoordBBox(openvdb::Coord(lo), openvdb::Coord(hi)), v, true);
        g->tree().voxelizeActiveTiles();
        g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
        g->setName("density");
        g->setGridClass(openvdb::GRID_FOG_VOLUME);
        return g;
    }

    /// Two blobs of 12^3 voxels 290 voxels apart (voxel size 0.01): sparseJob() sees both.
    std::shared_ptr<LoadedGrid> sparseBlobs() const
    {
        auto g = openvdb::FloatGrid::create(0.0f);
        auto acc = g->getAccessor();
        std::mt19937 rng(9);
        std::uniform_real_distribution<float> val(0.2f, 1.0f);
        for (int x = 0; x < 12; ++x)
            for (int y = 0; y < 12; ++y)
                for (int z = 0; z < 12; ++z) {
                    acc.setValue(openvdb::Coord(x - 150, y, z), val(rng));
                    acc.setValue(openvdb::Coord(x + 140, y + 30, z - 100), val(rng));
                }
        g->setTransform(openvdb::math::Transform::createLinearTransform(0.01));
        write(path("sparse.vdb"), {g});
        return loadGrid(path("sparse.vdb"));
    }

    std::string errorOf(const std::string& file, LoadOptions o = {})
    {
        try {
            loadGrid(file, o);
        } catch (const VolumeError& e) {
            return e.what();
        }
        return "(no error)";
    }

    fs::path dir;
};

Image renderSpec(const DensitySpec& spec, const RenderJob& job, RenderStats* stats = nullptr)
{
    Image image;
    const RenderStats s = renderCpu(spec, job, image, {}, 0);
    if (stats) *stats = s;
    return image;
}

RenderJob smallJob()
{
    RenderJob job;
    job.width = 40;
    job.height = 30;
    job.camera.position = Vec3(0.3f, 0.4f, 4.0f);
    job.camera.lookAt = Vec3(0.0f);
    job.camera.fovDegrees = 45.0f;
    job.medium.sigmaS = Vec3(3.0f);
    job.medium.sigmaA = Vec3(0.2f);
    job.lights.push_back(
        Light{LightType::Directional, normalize(Vec3(0.4f, 1.0f, 0.3f)), Vec3(), Vec3(1.0f), 3.0f});
    job.march.stepSize = 0.01f;
    job.march.shadowStepSize = 0.03f;
    return job;
}

DensitySpec gridSpec(const std::shared_ptr<LoadedGrid>& g, bool skip = true)
{
    DensitySpec spec;
    spec.hasGrid = true;
    spec.grid = makeGridField(*g, 1.0f, skip);
    spec.gridOwner = g;
    return spec;
}

/// A grid baked from a procedural field renders like the field itself; the bake reports its
/// progress plane by plane, up to 1.
TEST_F(Volume, BakedGridRendersLikeItsProceduralField)
{
    DensitySpec proc;
    FieldLeaf leaf;
    leaf.kind = FieldKind::SphereCutout;
    leaf.cutout =
        SphereCutout{Vec3(0.1f, 0.0f, 0.0f), 1.0f, Vec3(0.5f, 0.4f, 0.5f), 0.6f, 1.0f, 0.2f};
    proc.leaves.push_back(leaf);
    std::vector<double> done;
    bakeToVdb(proc, 0.02, path("baked.vdb"), {}, [&](double f) { done.push_back(f); });
    ASSERT_GT(done.size(), 2u);
    for (size_t i = 1; i < done.size(); ++i) EXPECT_GT(done[i], done[i - 1]);
    EXPECT_EQ(done.back(), 1.0);  // every plane sampled
    const auto grid = loadGrid(path("baked.vdb"));
    const RenderJob job = smallJob();
    const Image a = renderSpec(proc, job), b = renderSpec(gridSpec(grid), job);
    double err = 0.0, ref = 0.0, alphaErr = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i) {
        if (i % 4 == 3) {
            alphaErr = std::max(alphaErr, double(std::fabs(a.rgba[i] - b.rgba[i])));
        } else {
            err += std::pow(a.rgba[i] - b.rgba[i], 2.0);
            ref += std::pow(a.rgba[i], 2.0);
        }
    }
    EXPECT_LT(std::sqrt(err / ref), 0.02) << "relative RMS radiance difference";
    EXPECT_LT(alphaErr, 0.03);
    EXPECT_GT(ref, 0.0);
}

/// A temperature baked beside its density (bake's channels) emits as its procedural field does:
/// the baked voxels hold the field's temperatures, linear in x, so trilinear samples are exact;
/// the renders agree once each is brought to its own hottest temperature (the tables are
/// relative to it).
TEST_F(Volume, BakedTemperatureGridEmitsLikeItsField)
{
    DensitySpec proc;
    FieldLeaf box;
    box.kind = FieldKind::ConstantBox;
    box.box = ConstantBox{Bounds{Vec3(-0.5f), Vec3(0.5f)}, 1.0f};
    proc.leaves.push_back(box);
    FieldLeaf ramp;
    ramp.kind = FieldKind::LinearRamp;
    ramp.ramp = LinearRamp{Bounds{Vec3(-0.6f), Vec3(0.6f)}, 0.5f, Vec3(0.4f, 0.0f, 0.0f)};
    bakeToVdb(proc, 0.02, path("fire.vdb"), {BakedChannel{"temperature", ramp, 3000.0f, 0.0f}});
    const auto density = loadGrid(path("fire.vdb"));
    LoadOptions named;
    named.gridName = "temperature";
    const auto temperature = loadGrid(path("fire.vdb"), named);
    EXPECT_EQ(density->info.name, "density");
    EXPECT_NEAR(temperature->info.maxValue, 3000.0 * (0.5 + 0.4 * 0.52), 0.1);

    RenderJob job = smallJob();
    job.lights.clear();
    job.medium.sigmaA = Vec3(2.0f);
    job.medium.emission = Vec3(1.0f);
    RenderJob fromField = job, fromGrid = job;
    fromField.emitter = temperatureEmitter(ramp, 3000.0f, 0.0f);
    fromGrid.emitter = temperatureEmitter(
        EmissionSource(makeGridField(*temperature, 1.0f, true), temperature), 1.0f, 0.0f);
    fromGrid.medium.emission = Vec3(float(blackbodyXyz(fromGrid.emitter.hottest).y /
                                          blackbodyXyz(fromField.emitter.hottest).y));
    const Image a = renderSpec(proc, fromField), b = renderSpec(proc, fromGrid);
    double err = 0.0, ref = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i) {
        if (i % 4 == 3) continue;
        err += std::pow(double(a.rgba[i]) - b.rgba[i], 2.0);
        ref += std::pow(double(a.rgba[i]), 2.0);
    }
    EXPECT_GT(ref, 0.0);
    EXPECT_LT(std::sqrt(err / ref), 3e-3) << "relative RMS radiance difference";
}

/// A GridFile reads a .vdb once, in the child, for all the grids it was opened for: they still
/// load after the file is deleted, each the same grid however often it is asked for; a wanted
/// grid the file cannot give fails when it is loaded, naming it, and the others load.
TEST_F(Volume, GridFileReadsAVdbOnceForAllItsGrids)
{
    auto density = boxGrid(0, 9, 0.5f);
    auto sphere =
        openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0), 0.1f);
    sphere->setName("sphere");
    write(path("two.vdb"), {density, sphere});
    const GridFile file(path("two.vdb"), {"", "sphere", "nope"});
    fs::remove(path("two.vdb"));
    const auto first = file.load();
    LoadOptions named;
    named.gridName = "sphere";
    const auto a = file.load(named), b = file.load(named);
    EXPECT_EQ(first->info.name, "density");
    EXPECT_EQ(first->info.maxValue, 0.5);
    EXPECT_EQ(first->info.activeVoxels, 1000u);
    EXPECT_EQ(a->info.name, "sphere");
    EXPECT_EQ(a, b);
    ASSERT_FALSE(a->warnings.empty());
    EXPECT_EQ(a->warnings[0], "level set 'sphere' converted to a fog volume");
    EXPECT_EQ(a->phases.validate, first->phases.validate);  // the one parse, reported by each
    EXPECT_GT(a->phases.convert, 0.0);
    named.gridName = "nope";
    try {
        file.load(named);
        ADD_FAILURE() << "a grid the file does not hold was loaded";
    } catch (const VolumeError& e) {
        EXPECT_NE(std::string(e.what()).find("two.vdb: no grid named 'nope' (grids: density "
                                             "(float), sphere (float))"),
                  std::string::npos)
            << e.what();
    }
    // The grids render as a .nvdb of them does: the same buffer, whichever process made it.
    write(path("one.vdb"), {boxGrid(0, 9, 0.5f)});
    convertToNanoVdb(path("one.vdb"), path("one.nvdb"));
    const auto viaChild = loadGrid(path("one.vdb")), viaFile = loadGrid(path("one.nvdb"));
    EXPECT_EQ(viaChild->info.activeVoxels, viaFile->info.activeVoxels);
    EXPECT_EQ(viaChild->tables.brickValues, viaFile->tables.brickValues);
    EXPECT_EQ(viaChild->tables.majorantValues, viaFile->tables.majorantValues);
}

/// A constant grid (value 1 on voxels [0, 39]^3) under a rotated, scaled, translated transform.
/// Trilinear density is 1 on [0, 39] and ramps linearly to 0 over one voxel outside, so a ray
/// crossing only faces (not edges) integrates to the chord of the box [-0.5, 39.5]^3 in index
/// space; T = exp(-sigma_t * that chord in world units).
TEST_F(Volume, HomogeneousGridMatchesChordUnderAffineTransform)
{
    auto g = boxGrid(0, 39, 1.0f);
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preScale(openvdb::Vec3d(0.05, 0.08, 0.03));
    m.postRotate(openvdb::math::Z_AXIS, 0.6);
    m.postRotate(openvdb::math::X_AXIS, -0.4);
    m.postTranslate(openvdb::Vec3d(1.0, -2.0, 0.5));
    g->setTransform(openvdb::math::Transform::createLinearTransform(m));
    write(path("box.vdb"), {g});
    const auto grid = loadGrid(path("box.vdb"));
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> u(8.0, 31.0);
    int tested = 0;
    for (int k = 0; k < 400 && tested < 60; ++k) {
        // A random index-space chord through the box's interior; keep it only if it enters and
        // leaves through faces more than 2 voxels from any edge.
        const openvdb::Vec3d p(u(rng), u(rng), u(rng));
        const Vec3 d = test::randomUnit(rng);
        const openvdb::Vec3d dir(d.x, d.y, d.z);
        double t0 = -1e30, t1 = 1e30;
        for (int a = 0; a < 3; ++a) {
            double s0 = (-0.5 - p[a]) / dir[a], s1 = (39.5 - p[a]) / dir[a];
            if (s0 > s1) std::swap(s0, s1);
            t0 = std::max(t0, s0);
            t1 = std::min(t1, s1);
        }
        auto onFace = [&](const openvdb::Vec3d& q) {
            int inside = 0;
            for (int a = 0; a < 3; ++a) inside += q[a] > 1.5 && q[a] < 37.5;
            return inside >= 2;
        };
        if (!onFace(p + dir * t0) || !onFace(p + dir * t1)) continue;
        // World-space ray and chord.
        const openvdb::Vec3d w0 = g->indexToWorld(p + dir * (t0 - 3.0));
        const openvdb::Vec3d w1 = g->indexToWorld(p + dir * (t1 + 3.0));
        const openvdb::Vec3d wdir = (w1 - w0).unit();
        const double chord =
            (g->indexToWorld(p + dir * t1) - g->indexToWorld(p + dir * t0)).length();
        const Ray ray{Vec3(float(w0.x()), float(w0.y()), float(w0.z())),
                      Vec3(float(wdir.x()), float(wdir.y()), float(wdir.z()))};
        SceneView s = test::transmittanceView(4096, Vec3(2.0f));
        const Vec3 t = test::transmittance(sampler, s, ray, Attenuation::OpticalDepth);
        EXPECT_NEAR(std::log(double(t.x)) / (-2.0 * chord), 1.0, 2e-4) << "chord " << chord;
        ++tested;
    }
    EXPECT_GE(tested, 30);
}

RenderJob sparseJob()
{
    RenderJob job = smallJob();
    job.camera.position = Vec3(0.0f, 0.2f, 5.0f);
    job.camera.lookAt = Vec3(0.0f, 0.15f, -0.5f);
    return job;
}

/// A sparse grid (two small blobs far apart): skipping empty nodes gives the same image with
/// far fewer density samples.
TEST_F(Volume, SkippingEmptySpaceKeepsTheImageAndTakesFewerSamples)
{
    const auto grid = sparseBlobs();
    RenderJob job = sparseJob();
    job.march.stepSize = 0.005f;
    RenderStats on, off;
    const Image a = renderSpec(gridSpec(grid, true), job, &on);
    const Image b = renderSpec(gridSpec(grid, false), job, &off);
    double maxDiff = 0.0, sum = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i) {
        maxDiff = std::max(maxDiff, double(std::fabs(a.rgba[i] - b.rgba[i])));
        sum += b.rgba[i];
    }
    EXPECT_GT(sum, 0.0) << "the blobs are not in view";
    EXPECT_LE(maxDiff, 1e-6);
    EXPECT_LT(on.densitySamples * 5, off.densitySamples)
        << "skipping took " << on.densitySamples << " samples, marching " << off.densitySamples;
}

/// Steps that span a majorant cell (8 voxels) or more take every sample (finding the empty
/// span would cost more than the samples it saves): the same samples as without skipping.
/// Steps of a fifth of a cell skip.
TEST_F(Volume, SkippingIsLeftToStepsShorterThanACell)
{
    const auto grid = sparseBlobs();
    RenderJob job = sparseJob();
    job.march.stepSize = 0.24f;  // 24 voxels: 3 cells or more crossed per step on any ray
    job.march.shadowStepSize = 0.24f;
    RenderStats on, off;
    const Image a = renderSpec(gridSpec(grid, true), job, &on);
    const Image b = renderSpec(gridSpec(grid, false), job, &off);
    EXPECT_EQ(on.densitySamples, off.densitySamples);
    for (size_t i = 0; i < a.rgba.size(); ++i) ASSERT_EQ(a.rgba[i], b.rgba[i]) << i;
    job.march.stepSize = 0.016f;  // at most 0.35 cells per step
    job.march.shadowStepSize = 0.016f;
    renderSpec(gridSpec(grid, true), job, &on);
    renderSpec(gridSpec(grid, false), job, &off);
    EXPECT_LT(on.densitySamples * 2, off.densitySamples);
}

/// No sample in a skipped span exceeds the density asked for (0: none has density): the
/// majorant cells bound trilinear sampling, including the voxel layer past each cell.
TEST_F(Volume, EmptySpansAreConservative)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    ASSERT_NE(field.majorants.values, nullptr);
    std::mt19937 rng(2);
    const Bounds b = field.worldBox;
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (const float minDensity : {0.0f, 0.05f}) {
        int skipped = 0;
        for (int k = 0; k < 3000; ++k) {
            const Vec3 p = b.lo + (b.hi - b.lo) * Vec3(u(rng), u(rng), u(rng));
            const Ray ray{p, test::randomUnit(rng)};
            Interval seg;
            ASSERT_TRUE(field.clip(ray, 0.0f, kInf, seg));
            // Past the array of cells nothing has density: the answer may be +inf there.
            const float end = std::min(alongRay(sampler, ray).emptyUntil(0.0f, minDensity), seg.t1);
            if (end <= 0.0f) continue;
            ++skipped;
            for (int j = 0; j <= 256; ++j)
                ASSERT_LE(sampler(ray.at(end * j / 256.0f * 0.999f)), minDensity)
                    << "ray " << k << ", " << j << "/256 of the skipped span";
        }
        EXPECT_GT(skipped, 300) << "min density " << minDensity;
    }
}

/// A shadow ray's float clip (GridRaySampler::clip) finds the segment the double-precision
/// clip of primary rays finds, for rays from inside the box: random directions, directions
/// along axes, and directions with a component too small for its float inverse.
TEST_F(Volume, ShadowClipAgreesWithTheDoubleClip)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    std::mt19937 rng(5);
    const Bounds b = field.worldBox;
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int k = 0; k < 3000; ++k) {
        const Vec3 p = b.lo + (b.hi - b.lo) * Vec3(u(rng), u(rng), u(rng));
        Vec3 d = test::randomUnit(rng);
        if (k % 3 == 1) d[k % 2] = 0.0f;    // parallel to a slab
        if (k % 3 == 2) d[k % 2] = 1e-41f;  // parallel but for a denormal
        const Ray ray{p, d};
        const float tmax = k % 5 == 0 ? 0.1f : kInf;  // a point light's distance, or none
        Interval exact, fast;
        const bool hit = field.clip(ray, 0.0f, tmax, exact);
        ASSERT_EQ(alongRay(sampler, ray).clip(0.0f, tmax, fast), hit) << "ray " << k;
        if (!hit) continue;
        EXPECT_EQ(fast.t0, 0.0f) << "ray " << k;
        EXPECT_NEAR(fast.t1, exact.t1, 1e-5f * exact.t1) << "ray " << k;
        EXPECT_NEAR(fast.length, exact.length, 1e-5f * exact.length) << "ray " << k;
    }
}

/// No trilinear sample exceeds the majorant of the cell it lies in (random points over the
/// whole array of cells, and points on cell faces and in each cell's last voxel layer).
TEST_F(Volume, NoSampleExceedsItsCellMajorant)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    const MajorantGrid& m = field.majorants;
    const float size = float(1 << m.shift);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    int occupied = 0;
    for (int k = 0; k < 200000; ++k) {
        int c[3];
        Vec3 p;
        for (int a = 0; a < 3; ++a) {
            c[a] = std::min(m.n[a] - 1, int(u(rng) * float(m.n[a])));
            // A third of the points on the cell's low face or in its last voxel layer.
            const float r = u(rng);
            const float f =
                k % 3 == 0 ? 0.0f : (k % 3 == 1 ? (size - std::max(r, 1e-3f)) / size : r);
            p[a] = float(m.origin[a]) + size * (float(c[a]) + f);
        }
        const float bound = m.at(c[0], c[1], c[2]);
        occupied += bound > 0.0f;
        ASSERT_LE(sampler.atIndex(p), bound) << "cell " << c[0] << " " << c[1] << " " << c[2];
    }
    EXPECT_GT(occupied, 1000);
}

/// A minimum density (vdb_render's density cutoff) makes thinner samples empty: above the
/// grid's maximum nothing is seen; in between, skipping still leaves the image as marching it
/// sample by sample does, and skips more.
TEST_F(Volume, MinDensityTreatsThinSamplesAsEmpty)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    RenderJob job = smallJob();
    RenderStats plain, thin, thinNoSkip, none;
    renderSpec(gridSpec(grid), job, &plain);
    job.march.minDensity = 0.2f;
    const Image a = renderSpec(gridSpec(grid), job, &thin);
    const Image b = renderSpec(gridSpec(grid, false), job, &thinNoSkip);
    for (size_t i = 0; i < a.rgba.size(); ++i) ASSERT_NEAR(a.rgba[i], b.rgba[i], 1e-6f) << i;
    EXPECT_LT(thin.densitySamples, thinNoSkip.densitySamples);
    EXPECT_LT(thin.densitySamples, plain.densitySamples);
    job.march.minDensity = 1.5f;  // the cloud's densities are at most 1
    const Image c = renderSpec(gridSpec(grid), job, &none);
    for (size_t i = 0; i < c.rgba.size(); ++i) ASSERT_EQ(c.rgba[i], 0.0f) << i;
    EXPECT_EQ(none.shadowSamples, 0u);
}

/// The majorant cells hold the largest voxel a sample in them can read: a single voxel raises
/// its own cell and, on a cell's low faces (one, two or three of them), the cells below them,
/// and no other cell.
TEST_F(Volume, MajorantsCoverTheTrilinearStencil)
{
    auto g = openvdb::FloatGrid::create(0.0f);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->tree().setValue(openvdb::Coord(16, 20, 21), 0.5f);  // on the low x face of a cell
    g->tree().setValue(openvdb::Coord(3, 4, 5), 0.25f);    // inside a cell
    g->tree().setValue(openvdb::Coord(24, 24, 5), 0.75f);  // on the low x and y faces
    g->tree().setValue(openvdb::Coord(32, 40, 48), 1.0f);  // on a cell's low corner
    write(path("two.vdb"), {g});
    const auto grid = loadGrid(path("two.vdb"));
    const MajorantGrid& m = grid->tables.majorants;
    ASSERT_EQ(m.shift, 3);
    int raised = 0;
    for (int x = 0; x < m.n[0]; ++x)
        for (int y = 0; y < m.n[1]; ++y)
            for (int z = 0; z < m.n[2]; ++z) {
                const int cx = m.origin[0] + 8 * x, cy = m.origin[1] + 8 * y,
                          cz = m.origin[2] + 8 * z;
                auto reads = [&](int vx, int vy, int vz) {  // cell [c, c + 8] holds the voxel
                    return vx >= cx && vx <= cx + 8 && vy >= cy && vy <= cy + 8 && vz >= cz &&
                           vz <= cz + 8;
                };
                float expected = 0.0f;
                if (reads(16, 20, 21)) expected = 0.5f;
                if (reads(3, 4, 5)) expected = std::max(expected, 0.25f);
                if (reads(24, 24, 5)) expected = std::max(expected, 0.75f);
                if (reads(32, 40, 48)) expected = std::max(expected, 1.0f);
                EXPECT_EQ(m.at(x, y, z), expected) << x << " " << y << " " << z;
                raised += expected > 0.0f;
            }
    // (3,4,5)'s cell; (16,20,21)'s and the one below in x; 2 x 2 cells for (24,24,5); and
    // 2 x 2 x 2 for (32,40,48).
    EXPECT_EQ(raised, 15);
}

/// The brick table reads every voxel as the tree does (leaves, tiles of two values, background,
/// negative coordinates, the layer beyond the index box), and trilinear samples through it
/// equal those taken through the tree bit for bit, across block faces too.
TEST_F(Volume, BrickTableReadsWhatTheTreeHolds)
{
    auto g = openvdb::FloatGrid::create(0.0f);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->fill(openvdb::CoordBBox(openvdb::Coord(-40), openvdb::Coord(23)), 0.5f, true);  // tiles
    g->fill(openvdb::CoordBBox(openvdb::Coord(24, -8, -8), openvdb::Coord(39, 7, 7)), 0.25f, true);
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> coord(-45, 45);
    std::uniform_real_distribution<float> value(0.0f, 1.0f);
    for (int k = 0; k < 400; ++k)  // leaves among the tiles and outside them
        g->tree().setValue(openvdb::Coord(coord(rng), coord(rng), coord(rng)), value(rng));
    write(path("tiles.vdb"), {g});
    const auto grid = loadGrid(path("tiles.vdb"));
    const GridField field = makeGridField(*grid, 1.0f, true);
    ASSERT_NE(field.bricks.cells, nullptr);
    EXPECT_GE(field.bricks.tileCount, 3u) << "0.5, 0.25 and the background";
    EXPECT_GT(field.bricks.brickCount, grid->grid()->tree().nodeCount(0))
        << "leaves, and the blocks below their faces";
    GridField tree = field;
    tree.bricks.cells = nullptr;
    const GridSampler viaTable(field), viaTree(tree);
    const auto& nano = grid->grid()->tree();
    const Bounds b = field.indexBox;
    int filled = 0;
    for (int x = int(b.lo.x) - 2; x <= int(b.hi.x) + 2; ++x)
        for (int y = int(b.lo.y) - 2; y <= int(b.hi.y) + 2; ++y)
            for (int z = int(b.lo.z) - 2; z <= int(b.hi.z) + 2; ++z) {
                const float v = nano.getValue(nanovdb::Coord(x, y, z));
                ASSERT_EQ(viaTable.atIndex(Vec3(float(x), float(y), float(z))), v)
                    << x << " " << y << " " << z;
                filled += v == 0.5f || v == 0.25f;
            }
    EXPECT_GT(filled, 60000);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int k = 0; k < 200000; ++k) {
        const Vec3 p =
            b.lo - Vec3(2.0f) + (b.hi - b.lo + Vec3(4.0f)) * Vec3(u(rng), u(rng), u(rng));
        ASSERT_EQ(viaTable.atIndex(p), viaTree.atIndex(p)) << p.x << " " << p.y << " " << p.z;
    }
    // Stencils based in a block's last voxel layer read its neighbours' first (7 of 8 axes
    // combinations cross a face there).
    for (int k = 0; k < 100000; ++k) {
        Vec3 p = b.lo - Vec3(2.0f) + (b.hi - b.lo + Vec3(4.0f)) * Vec3(u(rng), u(rng), u(rng));
        for (int a = 0; a < 3; ++a)
            if (k & (1 << a)) p[a] = std::floor(p[a] / 8.0f) * 8.0f + 7.0f + u(rng);
        ASSERT_EQ(viaTable.atIndex(p), viaTree.atIndex(p)) << p.x << " " << p.y << " " << p.z;
    }
}

/// The march tests' lights on the cloud grid: a directional and a point light.
const Light kCloudLights[2] = {
    Light{LightType::Directional, normalize(Vec3(0.3f, 1.0f, 0.2f)), Vec3(), Vec3(1.0f), 2.0f},
    Light{LightType::Point, Vec3(), Vec3(0.5f, 1.5f, 0.5f), Vec3(1.0f, 0.8f, 0.6f), 4.0f}};

/// Case c (0 to 7) of the march tests on the cloud grid: 37 or 300 steps (bit 0), 10 or
/// `longShadow` shadow steps (bit 1), jitter (bit 2), `cutoff` where bits 0 and 1 are set, a
/// density threshold in case 6; both kCloudLights.
SceneView cloudMarchCase(int c, int longShadow, float cutoff)
{
    SceneView s;
    s.medium.sigmaS = Vec3(2.0f, 2.5f, 3.0f);
    s.medium.sigmaA = Vec3(0.3f);
    s.lights = kCloudLights;
    s.lightCount = 2;
    s.march.steps = (c & 1) ? 37 : 300;
    s.march.shadowSteps = (c & 2) ? 10 : longShadow;
    s.march.jitter = c & 4;
    s.march.cutoff = (c & 3) == 3 ? cutoff : 0.0f;
    s.march.minDensity = c == 6 ? 0.05f : 0.0f;
    return s;
}

/// A ray from outside the box b in a random direction through a random point of its middle.
Ray rayThroughMiddle(const Bounds& b, std::mt19937& rng)
{
    const Vec3 centre = (b.lo + b.hi) * 0.5f, size = b.hi - b.lo;
    const Vec3 dir = test::randomUnit(rng);
    const Vec3 through = centre + size * 0.3f * test::randomUnit(rng);
    return Ray{through - dir * 2.0f * length(size), dir};
}

/// The majorant iterator's spans tile a ray: each begins where the last ended, none is empty
/// but the last, and no sample inside a span exceeds its bound; once it reports no exit, the
/// rest of the ray holds nothing (random rays through the cloud grid's middle).
TEST_F(Volume, MajorantSpansTileTheRayAndBoundItsSamples)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    std::mt19937 rng(17);
    int spans = 0, occupied = 0;
    for (int k = 0; k < 400; ++k) {
        const Ray ray = rayThroughMiddle(field.worldBox, rng);
        Interval seg;
        ASSERT_TRUE(field.clip(ray, 0.0f, kInf, seg)) << "ray " << k;
        const auto along = alongRay(sampler, ray);
        MajorantIterator it = along.majorants(seg.t0);
        float from = seg.t0;
        for (;;) {
            const float to = std::min(it.exit(), seg.t1);
            ASSERT_GE(to, from) << "ray " << k;
            ++spans;
            occupied += it.bound() > 0.0f;
            for (int j = 1; j < 16; ++j) {
                const float t = from + (to - from) * float(j) / 16.0f;
                ASSERT_LE(along(t), it.bound()) << "ray " << k << " at t " << t;
            }
            if (!(it.exit() < seg.t1)) break;
            from = it.exit();
            it.advance();
        }
    }
    EXPECT_GT(spans, 400 * 10);
    EXPECT_GT(occupied, 400);
}

/// Skipping empty space changes no lit sample: marches of the cloud grid with and without it
/// sum the same radiance and transmittance bit for bit (shadow rays toward two lights, jitter,
/// a cutoff, a density threshold, two attenuation variants), and skipping takes fewer primary
/// samples on most rays.
TEST_F(Volume, SkippingChangesNoLitSample)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField skipping = makeGridField(*grid, 1.0f, true);
    const GridField every = makeGridField(*grid, 1.0f, false);
    const GridSampler withSkips(skipping), without(every);
    std::mt19937 rng(21);
    int fewer = 0, rays = 0;
    for (int c = 0; c < 8; ++c) {
        const SceneView s = cloudMarchCase(c, 101, 0.01f);
        for (int k = 0; k < 24; ++k) {
            const Ray ray = rayThroughMiddle(skipping.worldBox, rng);
            const uint32_t key = uint32_t(1000 * c + k);
            const auto march = [&](const GridSampler& sampler) {
                return c % 2 ? marchRay<Attenuation::OpticalDepth>(sampler, s, ray, key)
                             : marchRay<Attenuation::Incremental>(sampler, s, ray, key);
            };
            const RaySample a = march(withSkips), b = march(without);
            ASSERT_TRUE(sameLight(a, b)) << "case " << c << " ray " << k;
            ASSERT_LE(a.primarySamples, b.primarySamples) << "case " << c << " ray " << k;
            fewer += a.primarySamples < b.primarySamples;
            ++rays;
        }
    }
    EXPECT_GT(fewer, rays / 2);
}

/// Tiny and huge voxels (issue 6's extremes): a constant grid of 40 voxels a side at voxel sizes
/// 2e-5 to 1e6 world units, crossed through two faces: T = exp(-sigma_t * 40 voxels), the same
/// optical depth (2) at every size, to 1e-4, for every variant. (OpenVDB itself refuses uniform
/// voxels under about 1.44e-5: its scale map needs a determinant of at least 3e-15.)
TEST_F(Volume, TinyAndHugeVoxelsKeepTheChord)
{
    for (double voxel : {2e-5, 1e-3, 1.0, 1e3, 1e6}) {
        write(path("box.vdb"), {boxGrid(0, 39, 1.0f, voxel)});
        const auto grid = loadGrid(path("box.vdb"));
        const GridField field = makeGridField(*grid, 1.0f, true);
        const GridSampler sampler(field);
        const float v = float(voxel);
        // Index x, y inside the constant core; z from outside through both faces, where the
        // trilinear ramps (one voxel each) add half a voxel to each side of [0, 39].
        const Ray ray{Vec3(19.3f * v, 17.7f * v, -20.0f * v), Vec3(0.0f, 0.0f, 1.0f)};
        const SceneView s = test::transmittanceView(4096, Vec3(float(2.0 / (40.0 * voxel))));
        for (Attenuation a : test::kAllVariants) {
            const Vec3 t = test::transmittance(sampler, s, ray, a);
            EXPECT_NEAR(std::log(double(t.x)) / -2.0, 1.0, 1e-4)
                << "voxel " << voxel << " variant " << int(a);
        }
    }
}

TEST_F(Volume, NanoVdbRoundTripRendersTheSame)
{
    const std::string vdb = std::string(VDBMARCH_DATA) + "/grids/cloud.vdb";
    convertToNanoVdb(vdb, path("cloud.nvdb"));
    const RenderJob job = smallJob();
    const auto fromVdb = loadGrid(vdb), fromNano = loadGrid(path("cloud.nvdb"));
    const GridInfo described = describeFile(vdb).at(0);  // OpenVDB's own minimum and maximum
    for (const GridInfo& info : {fromVdb->info, fromNano->info}) {
        EXPECT_EQ(info.minValue, described.minValue);
        EXPECT_EQ(info.maxValue, described.maxValue);
        EXPECT_EQ(info.activeVoxels, described.activeVoxels);
    }
    const Image a = renderSpec(gridSpec(fromVdb), job);
    const Image b = renderSpec(gridSpec(fromNano), job);
    ASSERT_EQ(a.rgba.size(), b.rgba.size());
    for (size_t i = 0; i < a.rgba.size(); ++i) ASSERT_EQ(a.rgba[i], b.rgba[i]) << i;
}

/// The VmFlags of the mapping that holds `p` (/proc/self/smaps), empty where none does.
std::string mappingFlags(const void* p)
{
    std::ifstream smaps("/proc/self/smaps");
    const auto at = reinterpret_cast<uintptr_t>(p);
    bool inside = false;
    for (std::string line; std::getline(smaps, line);) {
        unsigned long long lo = 0, hi = 0;
        char dash = 0;
        if (std::sscanf(line.c_str(), "%llx%c%llx", &lo, &dash, &hi) == 3 && dash == '-')
            inside = at >= lo && at < hi;
        else if (inside && line.rfind("VmFlags:", 0) == 0)
            return line;
    }
    return {};
}

/// An .nvdb grid, its majorant cells and its bricks are read into memory asked to lie on huge
/// pages (core/huge_pages.h), as a large vector is; small vectors come from malloc, and every
/// one starts at zero.
TEST_F(Volume, LargeBuffersAreAskedForHugePages)
{
    std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string modes;
    std::getline(thp, modes);
    if (modes.empty() || modes.find("[never]") != std::string::npos)
        GTEST_SKIP() << "this kernel gives no transparent huge pages";
    if (std::getenv("VDBMARCH_SMALL_PAGES")) GTEST_SKIP() << "VDBMARCH_SMALL_PAGES is set";
    const LargeVector<float> large(size_t(3) << 20);
    EXPECT_NE(mappingFlags(large.data()).find(" hg"), std::string::npos);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(large.data()) % (2u << 20), 0u);
    EXPECT_TRUE(std::all_of(large.begin(), large.end(), [](float v) { return v == 0.0f; }));
    const LargeVector<float> small(100);
    EXPECT_EQ(mappingFlags(small.data()).find(" hg"), std::string::npos);
    EXPECT_TRUE(std::all_of(small.begin(), small.end(), [](float v) { return v == 0.0f; }));

    // The cloud grid is 3.3 MiB as NanoVDB, its bricks 6.6 MiB.
    convertToNanoVdb(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb", path("cloud.nvdb"));
    const auto grid = loadGrid(path("cloud.nvdb"));
    ASSERT_GE(grid->handle.size(), size_t(2) << 20);
    EXPECT_NE(mappingFlags(grid->grid()).find(" hg"), std::string::npos);
    EXPECT_NE(mappingFlags(grid->tables.brickValues.data()).find(" hg"), std::string::npos);
}

TEST_F(Volume, InfoDescribesEveryGrid)
{
    auto vec = openvdb::Vec3SGrid::create();
    vec->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3f(1, 0, 0));
    vec->setName("vel");
    write(path("two.vdb"), {boxGrid(0, 3, 0.5f), vec});
    const auto info = describeFile(path("two.vdb"));
    ASSERT_EQ(info.size(), 2u);
    EXPECT_EQ(info[0].name, "density");
    EXPECT_TRUE(info[0].isFloat);
    EXPECT_EQ(info[0].activeVoxels, 64u);
    EXPECT_EQ(info[0].indexMax[2], 3);
    EXPECT_DOUBLE_EQ(info[0].maxValue, 0.5);
    EXPECT_NEAR(info[0].worldMax[0], 0.3, 1e-9);
    EXPECT_EQ(info[1].name, "vel");
    EXPECT_FALSE(info[1].isFloat);
}

// ---- bad input: each its own message ----

TEST_F(Volume, MissingAndNonVdbFiles)
{
    EXPECT_NE(errorOf(path("none.vdb")).find("none.vdb: cannot open the file"), std::string::npos);
    std::ofstream(path("text.vdb")) << "this is not a grid file at all";
    EXPECT_EQ(errorOf(path("text.vdb")), path("text.vdb") + ": not a VDB or NanoVDB file");
    std::ofstream(path("tiny.vdb")) << "x";
    EXPECT_NE(errorOf(path("tiny.vdb")).find("not a VDB or NanoVDB file (too short)"),
              std::string::npos);
}

TEST_F(Volume, TruncatedAndCorruptedFiles)
{
    const std::string src = std::string(VDBMARCH_DATA) + "/grids/cloud.vdb";
    std::ifstream in(src, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    for (size_t cut : {size_t(8), size_t(200), bytes.size() / 2, bytes.size() - 1}) {
        std::ofstream(path("cut.vdb"), std::ios::binary) << bytes.substr(0, cut);
        const std::string e = errorOf(path("cut.vdb"));
        EXPECT_NE(e.find("cut.vdb: truncated or corrupt VDB file"), std::string::npos)
            << cut << ": " << e;
    }
    // Flipped bytes in the header and in the data: an error or a valid grid, never a crash.
    std::mt19937 rng(1);
    int refused = 0;
    for (int k = 0; k < 12; ++k) {
        std::string b = bytes;
        const size_t pos = k < 6 ? 8 + rng() % 400 : 8 + rng() % (b.size() - 16);
        for (int j = 0; j < 4; ++j) b[pos + j] = char(~b[pos + j]);
        std::ofstream(path("flip.vdb"), std::ios::binary) << b;
        const std::string e = errorOf(path("flip.vdb"));
        if (e != "(no error)") {
            ++refused;
            EXPECT_EQ(e.rfind(path("flip.vdb") + ": ", 0), 0u) << e;
        }
    }
    EXPECT_GE(refused, 2);
    // A NanoVDB file with a flipped byte fails its checksum; a truncated one is refused.
    convertToNanoVdb(src, path("c.nvdb"));
    std::ifstream nin(path("c.nvdb"), std::ios::binary);
    std::string nano((std::istreambuf_iterator<char>(nin)), {});
    std::ofstream(path("cut.nvdb"), std::ios::binary) << nano.substr(0, nano.size() / 2);
    EXPECT_NE(errorOf(path("cut.nvdb")).find("cut.nvdb: "), std::string::npos);
    EXPECT_EQ(errorOf(path("cut.nvdb")).find("(no error)"), std::string::npos);
    // The checksum covers every node: a byte flipped anywhere in the file's second half (its
    // leaves) is caught, 16 places from the middle to 64 bytes before the end.
    for (int k = 0; k < 16; ++k) {
        std::string b = nano;
        const size_t at = nano.size() / 2 + size_t(k) * (nano.size() / 2 - 64) / 15;
        b[at] = char(~b[at]);
        std::ofstream(path("leaf.nvdb"), std::ios::binary) << b;
        EXPECT_NE(errorOf(path("leaf.nvdb")).find("is corrupt (NanoVDB validation or checksum"),
                  std::string::npos)
            << at << ": " << errorOf(path("leaf.nvdb"));
    }
    nano[nano.size() / 2] = char(~nano[nano.size() / 2]);
    std::ofstream(path("flip.nvdb"), std::ios::binary) << nano;
    EXPECT_NE(errorOf(path("flip.nvdb")).find("is corrupt (NanoVDB validation or checksum failed)"),
              std::string::npos)
        << errorOf(path("flip.nvdb"));
    // Sizes in the segment header that the file cannot hold are refused before NanoVDB's reader
    // allocates them (the fuzzer's find: a flipped byte asked for 160 GB): the grid's size in
    // memory (the MetaData's first word, after the 16-byte Header), its size on disk, its name's.
    const auto patched = [&](size_t at, const void* value, size_t n) {
        std::string b = nano;
        b[nano.size() / 2] = char(~b[nano.size() / 2]);  // undo the flip above
        std::memcpy(&b[at], value, n);
        std::ofstream(path("size.nvdb"), std::ios::binary) << b;
        return errorOf(path("size.nvdb"));
    };
    const uint64_t huge = uint64_t(160) << 30;
    const uint32_t longName = 1u << 30;
    EXPECT_NE(patched(16, &huge, 8).find("size.nvdb: corrupt NanoVDB file (grid 0 claims "),
              std::string::npos);
    EXPECT_NE(patched(24, &huge, 8).find("size.nvdb: corrupt NanoVDB file (grid 0 claims "),
              std::string::npos);
    EXPECT_NE(patched(16 + 136, &longName, 4)
                  .find("size.nvdb: corrupt NanoVDB file (a grid's name runs past the end"),
              std::string::npos)
        << patched(16 + 136, &longName, 4);
    // The fuzzer's second find: a name without its terminating zero, which NanoVDB's reader
    // takes as a C string and reads past (the grid is named "density", 8 bytes with its zero).
    const char notZero = 'x';
    EXPECT_NE(patched(16 + 176 + 7, &notZero, 1)
                  .find("size.nvdb: corrupt NanoVDB file (a grid's name does not end where"),
              std::string::npos)
        << patched(16 + 176 + 7, &notZero, 1);
    // The third: a grid type past NanoVDB's table (nanovdb::toStr reads past it).
    const uint32_t unknownType = 3276800;
    EXPECT_NE(patched(16 + 32, &unknownType, 4)
                  .find("size.nvdb: no float grid (grids: density (unknown type 3276800))"),
              std::string::npos)
        << patched(16 + 32, &unknownType, 4);
    // The fourth: a grid smaller than NanoVDB's grid header, which it reads past.
    const uint64_t tiny = 32;
    EXPECT_NE(patched(16, &tiny, 8).find("size.nvdb: corrupt NanoVDB file (grid 0 claims 32 "),
              std::string::npos)
        << patched(16, &tiny, 8);
    EXPECT_EQ(patched(16, &nano[16], 8), "(no error)");  // the file as written reads
    // A flipped version byte: NanoVDB's three lines advising to recompile become one saying
    // what they mean. A flipped byte of the grid's name is printed escaped, not raw.
    const char otherVersion = char(~nano[11]);
    EXPECT_NE(patched(11, &otherVersion, 1)
                  .find("size.nvdb: a NanoVDB file format version this build does not read"),
              std::string::npos)
        << patched(11, &otherVersion, 1);
    const char badName = char(0xff);
    patched(16 + 176, &badName, 1);
    try {
        describeFile(path("size.nvdb"));
        ADD_FAILURE() << "a grid name that no grid has was described";
    } catch (const VolumeError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("'\\xffensity'"), std::string::npos) << what;
        EXPECT_EQ(what.find('\xff'), std::string::npos) << what;
    }
}

/// A 106-byte file the fuzzer found: its parse asks for gigabytes. The converting child parses
/// within the describing child's room, so the render refuses it as `info` does, at once (it
/// used to fill the conversion's room for 8 s and then say it read past the end).
TEST_F(Volume, AnImpossibleSizeIsRefusedByTheRenderAsByInfo)
{
    const std::string bytes(
        "\x20\x42\x44\x56\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00"
        "\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x02\x00\x00\x00\x00\x00\x00\x00"
        "\x00\x00\xf0\xbf\x34\x33\x33\x33\x33\x32\xe3\xbf\x00\x00\x00\x00\x00\x00\xf0\xbf\x67\x66"
        "\x66\x66\x66\x66\xf6\x3f\x9a\x99\x99\x99\x99\x99\xe9\x3f\x33\x34\x33\x33\x33\x33\xf3\x3f"
        "\xfb\xff\xff\xff\xfd\xff\xff\xff\xfb\xff\xff\xff\x06\x00\xd6\xff\xff\x00",
        106);
    std::ofstream(path("size.vdb"), std::ios::binary) << bytes;
    // "an impossible size was read"; a sanitizer's allocator ends the child instead, the same
    // for both.
    std::string described;
    try {
        describeFile(path("size.vdb"));
        ADD_FAILURE() << "the file was described";
    } catch (const VolumeError& e) {
        described = e.what();
    }
    EXPECT_EQ(errorOf(path("size.vdb")), described);
    EXPECT_EQ(described.find("read past its end"), std::string::npos) << described;
}

/// OpenVDB files carry no checksum, but its writer stores each grid's active voxel count and
/// bounding box: a grid whose topology parses yet disagrees with them is refused, naming both.
TEST_F(Volume, TopologyThatDisagreesWithTheFilesStatisticsIsRefused)
{
    write(path("box.vdb"), {boxGrid(0, 3, 0.5f)});
    std::ifstream in(path("box.vdb"), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    // A metadatum is stored as its name, its type name and its value, each after its length
    // (int32): the value of "file_voxel_count" (int64) follows "int64" and the length 8.
    const auto valueAt = [&](const std::string& key, const std::string& type) {
        const size_t at = bytes.find(key);
        EXPECT_NE(at, std::string::npos) << key;
        return at + key.size() + 4 + type.size() + 4;
    };
    const size_t count = valueAt("file_voxel_count", "int64");
    int64_t stored = 0;
    std::memcpy(&stored, &bytes[count], 8);
    ASSERT_EQ(stored, 64);  // the 4^3 box, where the layout above is right
    EXPECT_EQ(errorOf(path("box.vdb")), "(no error)");
    const auto patched = [&](size_t at, const void* value, size_t n) {
        std::string b = bytes;
        std::memcpy(&b[at], value, n);
        std::ofstream(path("patched.vdb"), std::ios::binary) << b;
        return errorOf(path("patched.vdb"));
    };
    const int64_t more = 65;
    EXPECT_EQ(patched(count, &more, 8),
              path("patched.vdb") +
                  ": corrupt VDB file (grid 'density' holds 64 active voxels where the file's "
                  "statistics say 65)");
    const int32_t high[3] = {3, 4, 3};
    EXPECT_EQ(patched(valueAt("file_bbox_max", "vec3i"), high, 12),
              path("patched.vdb") +
                  ": corrupt VDB file (grid 'density' spans [0, 0, 0] to [3, 3, 3] where the "
                  "file's statistics say [0, 0, 0] to [3, 4, 3])");
    // A file written without the statistics is read as before.
    openvdb::io::File bare(path("bare.vdb"));
    bare.setGridStatsMetadataEnabled(false);
    bare.write(openvdb::GridPtrVec{boxGrid(0, 3, 0.5f)});
    bare.close();
    EXPECT_EQ(errorOf(path("bare.vdb")), "(no error)");
}

TEST_F(Volume, WrongGridTypesAndNames)
{
    auto vec = openvdb::Vec3SGrid::create();
    vec->tree().setValue(openvdb::Coord(0), openvdb::Vec3f(1, 0, 0));
    vec->setName("vel");
    auto ints = openvdb::Int32Grid::create();
    ints->tree().setValue(openvdb::Coord(0), 3);
    ints->setName("ids");
    auto bools = openvdb::BoolGrid::create();
    bools->tree().setValue(openvdb::Coord(0), true);
    bools->setName("mask");
    write(path("nofloat.vdb"), {vec, ints, bools});
    EXPECT_NE(errorOf(path("nofloat.vdb"))
                  .find("no float grid (grids: vel (vec3s), ids (int32), mask (bool))"),
              std::string::npos)
        << errorOf(path("nofloat.vdb"));
    LoadOptions named;
    named.gridName = "vel";
    EXPECT_NE(errorOf(path("nofloat.vdb"), named)
                  .find("grid 'vel' holds vec3s values; expected a float grid"),
              std::string::npos);
    named.gridName = "ids";
    EXPECT_NE(errorOf(path("nofloat.vdb"), named).find("grid 'ids' holds int32 values"),
              std::string::npos);
    named.gridName = "mask";
    EXPECT_NE(errorOf(path("nofloat.vdb"), named).find("grid 'mask' holds bool values"),
              std::string::npos);
    named.gridName = "smoke";
    EXPECT_NE(errorOf(path("nofloat.vdb"), named).find("no grid named 'smoke'"), std::string::npos);
}

TEST_F(Volume, EmptyGrid)
{
    auto g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    write(path("empty.vdb"), {g});
    EXPECT_NE(errorOf(path("empty.vdb")).find("grid 'density' is empty"), std::string::npos);
    write(path("nogrids.vdb"), {});
    EXPECT_NE(errorOf(path("nogrids.vdb")).find("the file holds no grids"), std::string::npos);
}

TEST_F(Volume, NanAndInfVoxelsAreRefusedOrReplaced)
{
    auto g = boxGrid(0, 7, 1.0f);
    g->tree().setValue(openvdb::Coord(2, 3, 4), std::nanf(""));
    g->tree().setValue(openvdb::Coord(5, 5, 5), INFINITY);
    write(path("nan.vdb"), {g});
    EXPECT_NE(errorOf(path("nan.vdb"))
                  .find("has 2 NaN or Inf voxels (first at [2, 3, 4]); use --nan-to-zero"),
              std::string::npos)
        << errorOf(path("nan.vdb"));
    LoadOptions fix;
    fix.nan = NanPolicy::ReplaceWithZero;
    const auto grid = loadGrid(path("nan.vdb"), fix);
    ASSERT_EQ(grid->warnings.size(), 1u);
    EXPECT_EQ(grid->warnings[0], "2 NaN or Inf voxels replaced with 0");
    EXPECT_EQ(grid->grid()->getAccessor().getValue(nanovdb::Coord(2, 3, 4)), 0.0f);
    EXPECT_EQ(grid->info.maxValue, 1.0);
}

/// An .nvdb written by another tool may hold NaN, Inf and negative voxels: its leaves are
/// checked on every core, leaf by leaf, as a .vdb's are.
TEST_F(Volume, NanoVdbNanAndNegativeVoxelsAreRefusedOrReplaced)
{
    const auto writeNano = [&](const std::string& name, const openvdb::FloatGrid& g) {
        nanovdb::io::writeGrid(path(name), nanovdb::openToNanoVDB(g));
    };
    auto g = boxGrid(0, 31, 1.0f);  // 64 leaves
    writeNano("clean.nvdb", *g);
    EXPECT_EQ(errorOf(path("clean.nvdb")), "(no error)");
    g->tree().setValue(openvdb::Coord(2, 3, 4), std::nanf(""));
    g->tree().setValue(openvdb::Coord(29, 30, 31), -INFINITY);
    g->tree().setValue(openvdb::Coord(17, 9, 1), -0.5f);
    writeNano("bad.nvdb", *g);
    EXPECT_NE(errorOf(path("bad.nvdb")).find("has 2 NaN or Inf voxels; use --nan-to-zero"),
              std::string::npos)
        << errorOf(path("bad.nvdb"));
    LoadOptions fix;
    fix.nan = NanPolicy::ReplaceWithZero;
    const auto grid = loadGrid(path("bad.nvdb"), fix);
    ASSERT_EQ(grid->warnings.size(), 2u);
    EXPECT_EQ(grid->warnings[0], "2 NaN or Inf voxels replaced with 0");
    EXPECT_EQ(grid->warnings[1], "1 negative voxels clamped to 0");
    const auto acc = grid->grid()->getAccessor();
    for (const nanovdb::Coord c :
         {nanovdb::Coord(2, 3, 4), nanovdb::Coord(29, 30, 31), nanovdb::Coord(17, 9, 1)})
        EXPECT_EQ(acc.getValue(c), 0.0f);
    EXPECT_EQ(acc.getValue(nanovdb::Coord(2, 3, 5)), 1.0f);
}

TEST_F(Volume, NegativeDensitiesAreClampedWithAWarning)
{
    auto g = boxGrid(0, 7, 1.0f);
    g->tree().setValue(openvdb::Coord(1, 1, 1), -0.5f);
    write(path("neg.vdb"), {g});
    const auto grid = loadGrid(path("neg.vdb"));
    ASSERT_EQ(grid->warnings.size(), 1u);
    EXPECT_EQ(grid->warnings[0], "1 negative voxels clamped to 0");
    EXPECT_EQ(grid->grid()->getAccessor().getValue(nanovdb::Coord(1, 1, 1)), 0.0f);
    EXPECT_GE(grid->info.minValue, 0.0);
}

TEST_F(Volume, LevelSetsAreConvertedToFog)
{
    auto g =
        openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.0f), 0.1f);
    g->setName("density");
    write(path("ls.vdb"), {g});
    const auto grid = loadGrid(path("ls.vdb"));
    ASSERT_FALSE(grid->warnings.empty());
    EXPECT_EQ(grid->warnings[0], "level set 'density' converted to a fog volume");
}

/// A transform that maps everything to a point cannot be inverted. OpenVDB refuses to build
/// one, so the file's scale is patched to 0 after writing.
TEST_F(Volume, ZeroTransformIsRefused)
{
    auto g = boxGrid(0, 7, 1.0f, 0.123456789);
    write(path("zero.vdb"), {g});
    std::ifstream in(path("zero.vdb"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    in.close();
    const double from = 0.123456789, to = 0.0;
    std::string pattern(reinterpret_cast<const char*>(&from), 8),
        repl(reinterpret_cast<const char*>(&to), 8);
    int patched = 0;
    for (size_t pos = bytes.find(pattern); pos != std::string::npos;
         pos = bytes.find(pattern, pos + 8)) {
        bytes.replace(pos, 8, repl);
        ++patched;
    }
    ASSERT_GT(patched, 0);
    std::ofstream(path("zero.vdb"), std::ios::binary) << bytes;
    const std::string e = errorOf(path("zero.vdb"));
    EXPECT_NE(e.find("zero.vdb: "), std::string::npos) << e;
    EXPECT_TRUE(e.find("non-invertible transform") != std::string::npos ||
                e.find("NaN or Inf entries") != std::string::npos ||
                e.find("corrupt") != std::string::npos)
        << e;
}

TEST_F(Volume, AbsurdlyLargeBoundingBoxIsRefused)
{
    auto g = boxGrid(0, 1, 1.0f, 1e9);
    g->tree().setValue(openvdb::Coord(1 << 20, 0, 0), 1.0f);
    write(path("huge.vdb"), {g});
    EXPECT_NE(errorOf(path("huge.vdb")).find("has an absurdly large bounding box"),
              std::string::npos)
        << errorOf(path("huge.vdb"));
}

/// Scene files name grids relative to themselves; steps can be given in voxels.
TEST_F(Volume, SceneReferencesGridRelativeToItselfWithVoxelSteps)
{
    fs::create_directories(dir / "grids");
    write(path("grids/box.vdb"), {boxGrid(0, 9, 1.0f, 0.05)});
    std::ofstream(path("scene.json")) << R"({"density": {"type": "grid", "file": "grids/box.vdb"},
        "render": {"step_size_voxels": 0.5, "shadow_step_size_voxels": 2}})";
    const Scene s = loadScene(path("scene.json"));
    EXPECT_TRUE(s.density.hasGrid);
    EXPECT_FLOAT_EQ(s.job.march.stepSize, 0.025f);
    EXPECT_FLOAT_EQ(s.job.march.shadowStepSize, 0.1f);
    std::ofstream(path("bad.json")) << R"({"density": {"type": "grid", "file": "grids/none.vdb"}})";
    try {
        loadScene(path("bad.json"));
        FAIL();
    } catch (const SceneError& e) {
        EXPECT_NE(std::string(e.what()).find("bad.json: density.file: "), std::string::npos)
            << e.what();
        EXPECT_NE(std::string(e.what()).find("none.vdb: cannot open the file"), std::string::npos)
            << e.what();
    }
    std::ofstream(path("vox.json"))
        << R"({"density": {"type": "sphere", "radius": 1}, "render": {"step_size_voxels": 1}})";
    EXPECT_THROW(loadScene(path("vox.json")), SceneError);
}

}  // namespace
}  // namespace vdbm
