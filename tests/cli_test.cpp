// The `volseg` command line as a user runs it: exit codes, --json, OUTDIR.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg {
namespace {

struct CliRun {
  int code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  std::string cmd = std::string(VOLSEG_CLI_PATH) + " " + args + " 2>&1";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(Cli, InspectValidMeshAsJson) {
  auto dir = test::temp_dir();
  auto file = (dir / "cube.ply").string();
  ASSERT_TRUE(write_mesh(file, fixtures::cube_six_colors(20, 4)).ok());
  CliRun r = run("inspect --json " + file);
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["valid"].get<bool>());
  EXPECT_EQ(j["faces"].get<size_t>(), 6u * 4 * 4 * 2);
  EXPECT_EQ(j["labels"].size(), 6u);
  EXPECT_NEAR(j["volume_mm3"].get<double>(), 8000.0, 1e-6);
  for (const auto& l : j["labels"]) EXPECT_EQ(l["patches"].get<size_t>(), 1u);
}

TEST(Cli, InspectOpenMeshExitsTwoAndNamesTheProblem) {
  auto dir = test::temp_dir();
  auto cube = fixtures::cube_six_colors(20, 2);
  cube.mesh.triangles.pop_back();
  cube.mesh.face_labels.pop_back();
  auto file = (dir / "open.off").string();
  ASSERT_TRUE(write_mesh(file, cube).ok());
  CliRun r = run("inspect " + file);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("OPEN_BOUNDARY"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("valid: no"), std::string::npos) << r.out;
}

TEST(Cli, UnreadableFilesExitTwo) {
  auto dir = test::temp_dir();
  EXPECT_EQ(run("inspect " + (dir / "missing.stl").string()).code, 2);
  std::ofstream(dir / "garbage.ply") << "this is not a ply file";
  CliRun r = run("inspect " + (dir / "garbage.ply").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("PARSE_ERROR"), std::string::npos) << r.out;
  EXPECT_EQ(run("segment --no-such-flag x -o y").code, 2);
  EXPECT_EQ(run("segment x.stl -o y --format nope").code, 2);
}

TEST(Cli, SegmentWritesPartsAssemblyAndReport) {
  auto dir = test::temp_dir();
  auto file = (dir / "sphere.obj").string();
  ASSERT_TRUE(write_mesh(file, fixtures::sphere_with_cap()).ok());
  auto out = dir / "out";
  CliRun r = run("segment " + file + " -o " + out.string() + " --target-tets 15000 --quiet");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(std::filesystem::exists(out / "part-00-body.stl"));
  EXPECT_TRUE(std::filesystem::exists(out / "part-01-cap.stl"));
  EXPECT_TRUE(std::filesystem::exists(out / "assembly.3mf"));
  std::ifstream f(out / "report.json");
  auto j = nlohmann::json::parse(f);
  size_t extra_pieces = 0;  // §3.4 bi-splits append pieces after the two regions' parts
  for (const auto& s : j["assembly"]["splits"]) extra_pieces += s["pieces"].size() - 1;
  EXPECT_EQ(j["parts"].size(), 2u + extra_pieces);
  EXPECT_TRUE(j["quality"]["verified"].get<bool>());
  EXPECT_EQ(j["quality"]["attribute_conformance"].get<double>(), 1.0);
  EXPECT_EQ(j["parameters"]["discretize"]["target_tets"].get<uint64_t>(), 15000u);
  for (const char* key : {"validate", "tetrahedralize", "label", "partition", "export", "total"})
    EXPECT_TRUE(j["timings_s"].contains(key)) << key;
  // The part files read back as closed meshes whose volumes add up to the input's.
  double sum = 0;
  for (const auto& p : j["parts"]) {
    auto part = read_mesh(out / p["file"].get<std::string>());
    ASSERT_TRUE(part.ok()) << part.error().to_string();
    EXPECT_TRUE(test::topology(part->mesh).closed_manifold_oriented());
    sum += signed_volume(part->mesh);
  }
  EXPECT_NEAR(sum, j["input"]["volume_mm3"].get<double>(),
              1e-6 * j["input"]["volume_mm3"].get<double>());
  // --quiet prints nothing.
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(Cli, SegmentReportsSmoothingAndWritesPlots) {
  auto dir = test::temp_dir();
  auto file = (dir / "sphere.ply").string();
  ASSERT_TRUE(write_mesh(file, fixtures::sphere_with_cap()).ok());
  auto out = dir / "out";
  CliRun r = run("segment " + file + " -o " + out.string() +
                 " --target-tets 15000 --quiet --plots --min-thickness 1.5");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* png : {"fitness.png", "thickness.png"}) {
    ASSERT_TRUE(std::filesystem::exists(out / png)) << png;
    std::ifstream f(out / png, std::ios::binary);
    char magic[4] = {};
    f.read(magic, 4);
    EXPECT_EQ(std::string(magic + 1, 3), "PNG") << png;
  }
  std::ifstream f(out / "report.json");
  auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["parameters"]["smoothing"]["min_thickness_mm"].get<double>(), 1.5);
  ASSERT_EQ(j["interfaces"].size(), 1u);
  const auto& i = j["interfaces"][0];
  // Smoothing lowered the interface's area and mean curvature, and the fitness history fell.
  EXPECT_LT(i["area_mm2"].get<double>(), i["before_smoothing"]["area_mm2"].get<double>());
  EXPECT_LT(i["mean_abs_curvature"].get<double>(),
            i["before_smoothing"]["mean_abs_curvature"].get<double>());
  auto fit = i["smoothing"]["fitness"].get<std::vector<double>>();
  ASSERT_GE(fit.size(), 2u);
  EXPECT_LT(fit.back(), fit.front());
  for (const auto& p : j["parts"]) {
    EXPECT_GT(p["wall_thickness"]["after_smoothing"]["samples"].get<size_t>(), 0u);
    EXPECT_GE(p["wall_thickness"]["after_smoothing"]["fraction_ok"].get<double>(), 0.99);
  }
  EXPECT_TRUE(j["quality"]["verified"].get<bool>());
}

// --exploded: exploded.3mf holds the same parts moved apart along the reported
// directions, exploded.png is a real PNG of the configured size, and
// report.json carries the assembly plan.
TEST(Cli, SegmentExplodedWritesTheViewAndThePlan) {
  auto dir = test::temp_dir();
  auto file = (dir / "sphere.obj").string();
  ASSERT_TRUE(write_mesh(file, fixtures::sphere_with_cap()).ok());
  auto out = dir / "out";
  CliRun r = run("segment " + file + " -o " + out.string() + " --target-tets 15000 --exploded");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("assembly plan verified"), std::string::npos) << r.out;
  std::ifstream f(out / "report.json");
  auto j = nlohmann::json::parse(f);
  ASSERT_TRUE(j["assembly"].is_object());
  EXPECT_TRUE(j["assembly"]["verified"].get<bool>());
  EXPECT_EQ(j["assembly"]["sequence"].size(), j["parts"].size());
  auto together = read_3mf_objects(out / "assembly.3mf");
  auto apart = read_3mf_objects(out / "exploded.3mf");
  ASSERT_TRUE(together.ok()) << together.error().to_string();
  ASSERT_TRUE(apart.ok()) << apart.error().to_string();
  ASSERT_EQ(apart->size(), together->size());
  ASSERT_EQ(apart->size(), j["parts"].size());
  ASSERT_GE(apart->size(), 2u);
  // Each object moved rigidly along its part's extraction direction (the
  // first off farthest), and the boxes' centres moved apart.
  auto centre = [](const TriMesh& m) {
    BoundingBox b = bounding_box(m.positions);
    return Vec3{(b.min[0] + b.max[0]) / 2, (b.min[1] + b.max[1]) / 2, (b.min[2] + b.max[2]) / 2};
  };
  auto dist = [](const Vec3& a, const Vec3& b) {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                     (a[2] - b[2]) * (a[2] - b[2]));
  };
  for (size_t i = 0; i < apart->size(); ++i) {
    const TriMesh &a = (*apart)[i].mesh.mesh, &t = (*together)[i].mesh.mesh;
    ASSERT_EQ(a.positions.size(), t.positions.size());
    const Vec3 shift{a.positions[0][0] - t.positions[0][0], a.positions[0][1] - t.positions[0][1],
                     a.positions[0][2] - t.positions[0][2]};
    const auto d = j["parts"][i]["extraction_direction"].get<std::vector<double>>();
    const double len = dist(shift, {0, 0, 0});
    EXPECT_GT(len, 1.0) << "part " << i << " moved";
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(shift[k], len * d[k], 1e-3 * len) << "part " << i;
  }
  double spread_apart = 0, spread_together = 0;  // sum of pairwise centre distances
  for (size_t a = 0; a < apart->size(); ++a)
    for (size_t b = a + 1; b < apart->size(); ++b) {
      spread_apart += dist(centre((*apart)[a].mesh.mesh), centre((*apart)[b].mesh.mesh));
      spread_together += dist(centre((*together)[a].mesh.mesh), centre((*together)[b].mesh.mesh));
    }
  EXPECT_GT(spread_apart, spread_together + 1.0);
  std::ifstream png(out / "exploded.png", std::ios::binary);
  ASSERT_TRUE(png.good());
  unsigned char head[24] = {};
  png.read(reinterpret_cast<char*>(head), 24);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(head) + 1, 3), "PNG");
  EXPECT_EQ(std::string(reinterpret_cast<char*>(head) + 12, 4), "IHDR");
  EXPECT_EQ((head[16] << 24) | (head[17] << 16) | (head[18] << 8) | head[19], 1000);
  EXPECT_EQ((head[20] << 24) | (head[21] << 16) | (head[22] << 8) | head[23], 750);
}

TEST(Cli, ExtractionOffAndBadExtractionOptions) {
  auto dir = test::temp_dir();
  auto file = (dir / "sphere.obj").string();
  ASSERT_TRUE(write_mesh(file, fixtures::sphere_with_cap()).ok());
  CliRun r = run("segment " + file + " -o " + (dir / "off").string() +
                 " --target-tets 15000 --quiet --extraction off");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir / "off" / "report.json");
  auto j = nlohmann::json::parse(f);
  EXPECT_TRUE(j["assembly"].is_null());
  EXPECT_FALSE(j["parameters"]["extraction"]["enabled"].get<bool>());
  EXPECT_TRUE(j["parts"][0]["extraction_direction"].is_null());
  EXPECT_EQ(run("segment " + file + " -o " + (dir / "x").string() +
                " --extraction off --exploded").code, 2);
  EXPECT_EQ(run("segment " + file + " -o " + (dir / "y").string() + " --max-splits -1").code, 2);
  EXPECT_EQ(run("segment " + file + " -o " + (dir / "z").string() + " --extraction maybe").code, 2);
}

// The partition's thickness step and the collapse's flips, each switched off
// from the command line: the report records the switch and the step's work.
TEST(Cli, ThinWallsAndFlipsSwitchOff) {
  auto dir = test::temp_dir();
  auto cube = (dir / "cube.obj").string();
  ASSERT_TRUE(write_mesh(cube, fixtures::cube_six_colors()).ok());
  auto thin_wall_tets = [&](const std::string& name, const std::string& switch_) {
    CliRun r = run("segment " + cube + " -o " + (dir / name).string() +
                   " --target-tets 15000 --min-thickness 3 --extraction off --quiet" + switch_);
    EXPECT_EQ(r.code, 0) << r.out;
    std::ifstream f(dir / name / "report.json");
    auto j = nlohmann::json::parse(f);
    EXPECT_EQ(j["parameters"]["partition"]["thin_walls"].get<bool>(), switch_.empty());
    return j["partition"]["thin_wall_tets"].get<uint64_t>();
  };
  // Each face of the cube is a part of its own, thinner than 3 mm at its rim.
  EXPECT_GT(thin_wall_tets("on", ""), 0u);
  EXPECT_EQ(thin_wall_tets("off", " --thin-walls off"), 0u);

  auto sphere = (dir / "sphere.obj").string();
  ASSERT_TRUE(write_mesh(sphere, fixtures::sphere_with_cap()).ok());
  auto flips = [&](const std::string& name, const std::string& switch_) {
    CliRun r = run("segment " + sphere + " -o " + (dir / name).string() + " --target-tets 30000 --quiet" + switch_);
    EXPECT_EQ(r.code, 0) << r.out;
    std::ifstream f(dir / name / "report.json");
    auto j = nlohmann::json::parse(f);
    EXPECT_EQ(j["parameters"]["extraction"]["collapse_flips"].get<bool>(), switch_.empty());
    EXPECT_EQ(j["parameters"]["extraction"]["trim"].get<bool>(), switch_.find("--trim off") == std::string::npos);
    EXPECT_LE(j["assembly"]["trimmed_parts"].get<uint64_t>(), j["assembly"]["trims_tried"].get<uint64_t>());
    EXPECT_EQ(j["assembly"]["split_choices"].size(), j["assembly"]["splits"].size());  // the search's record
    EXPECT_LE(j["assembly"]["split_retries"].get<int>(), j["parameters"]["extraction"]["split_retries"].get<int>());
    EXPECT_TRUE(j["assembly"]["seconds_by_step"]["retries"].is_number());
    EXPECT_LE(j["assembly"]["unblocked_edges"].get<uint64_t>(), j["assembly"]["collapsed_edges"].get<uint64_t>());
    return j["assembly"]["collapse_flips"].get<uint64_t>();
  };
  // At 30k tets the cap's cuts leave short edges only flips unblock (2-7 of them on seeds 1-4).
  EXPECT_GT(flips("flips-on", ""), 0u);
  EXPECT_EQ(flips("flips-off", " --flips off --trim off"), 0u);
  EXPECT_EQ(run("segment " + sphere + " -o " + (dir / "x").string() + " --thin-walls maybe").code, 2);
  EXPECT_EQ(run("segment " + sphere + " -o " + (dir / "y").string() + " --flips maybe").code, 2);
  EXPECT_EQ(run("segment " + sphere + " -o " + (dir / "z").string() + " --trim maybe").code, 2);
}

TEST(Cli, RadiusEdgeRatioReachesTetGenAndTheReport) {
  auto dir = test::temp_dir();
  auto file = (dir / "sphere.obj").string();
  ASSERT_TRUE(write_mesh(file, fixtures::sphere_with_cap()).ok());
  CliRun r = run("segment " + file + " -o " + (dir / "q").string() +
                 " --target-tets 15000 --radius-edge-ratio 2.5 --smoothing none --extraction off --quiet");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir / "q" / "report.json");
  auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["parameters"]["discretize"]["radius_edge_ratio"].get<double>(), 2.5);
  const std::string switches = j["tetgen_switches"].get<std::string>();
  EXPECT_NE(switches.find("q2.5"), std::string::npos) << switches;
  // Below the core's floor of 1.1 the command line refuses it before reading the input.
  CliRun bad = run("segment " + file + " -o " + (dir / "bad").string() + " --radius-edge-ratio 1.0");
  EXPECT_NE(bad.code, 0) << bad.out;
  EXPECT_NE(bad.out.find("--radius-edge-ratio"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad"));
  // NaN passes every range comparison: the command line must still refuse
  // it, and infinities, here and for the other lengths, locally and remotely.
  for (const std::string opt : {"--radius-edge-ratio nan", "--radius-edge-ratio inf", "--max-edge nan",
                                "--min-thickness -inf", "--min-thickness nan"}) {
    for (const std::string cmd : {"segment", "submit"}) {
      CliRun nan = run(cmd + " " + file + " -o " + (dir / "nan").string() + " " + opt);
      EXPECT_NE(nan.code, 0) << cmd << " " << opt << ": " << nan.out;
      EXPECT_NE(nan.out.find("finite"), std::string::npos) << cmd << " " << opt << ": " << nan.out;
      EXPECT_FALSE(std::filesystem::exists(dir / "nan")) << cmd << " " << opt;
    }
  }
}

TEST(Cli, SegmentBadInputExitsTwo) {
  auto dir = test::temp_dir();
  auto cube = fixtures::cube_six_colors(20, 2);
  cube.mesh.triangles.pop_back();
  cube.mesh.face_labels.pop_back();
  auto file = (dir / "open.stl").string();
  ASSERT_TRUE(write_mesh(file, cube).ok());
  CliRun r = run("segment " + file + " -o " + (dir / "out").string() + " --quiet");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("OPEN_BOUNDARY"), std::string::npos) << r.out;
}

// A report that cannot be written (here: report.json is /dev/full, a disk
// with no room) fails the command with the file and the reason.
TEST(Cli, SegmentSaysWhyTheReportCouldNotBeWritten) {
  auto dir = test::temp_dir();
  std::filesystem::create_directories(dir / "out");
  std::filesystem::create_symlink("/dev/full", dir / "out" / "report.json");
  CliRun r = run("segment " + std::string(VOLSEG_SOURCE_DIR) + "/samples/sphere_cap.obj -o " +
                 (dir / "out").string() + " --quiet");
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("report.json: No space left on device"), std::string::npos) << r.out;
}

TEST(Cli, HelpListsTheCommands) {
  CliRun r = run("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* cmd : {"inspect", "segment", "fixture", "paint", "convert"})
    EXPECT_NE(r.out.find(cmd), std::string::npos) << cmd;
}

}  // namespace
}  // namespace volseg
