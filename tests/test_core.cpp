// Random numbers, atomic files, strict YAML.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <thread>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "core/image.hpp"
#include "core/parallel.hpp"
#include "core/random.hpp"
#include "core/resources.hpp"
#include "core/text.hpp"
#include "core/yaml_util.hpp"
#include "test_util.hpp"

namespace fxr {
namespace {

TEST(Resources, ARelativeDefaultIsFoundInTheShareFolderOrSourceTreeAndAnythingElseStaysAsGiven) {
  namespace fs = std::filesystem;
  // The test binary is not installed: configs/ comes from the source tree.
  ASSERT_FALSE(fs::exists("configs/reasonable.yaml"));
  EXPECT_EQ(fs::weakly_canonical(resource_path("configs/reasonable.yaml")),
            fs::weakly_canonical(fs::path(FXR_CONFIGS_DIR) / "reasonable.yaml"));
  EXPECT_EQ(resource_path("configs/no_such.yaml"), fs::path("configs/no_such.yaml"));
  EXPECT_EQ(resource_path("/abs/x.yaml"), fs::path("/abs/x.yaml"));
  const fs::path here = fs::path(FXR_TEST_TMP) / "resource_here.yaml";
  write_file_atomic(here, "a: 1\n");
  EXPECT_EQ(resource_path(here), here);
}

TEST(CharacterRecord, NamesTheFileByNameAndHashAndIsFoundOnlyWithTheSameBytes) {
  namespace fs = std::filesystem;
  const fs::path root = fs::path(FXR_TEST_TMP) / "record";
  fs::remove_all(root);
  for (const char* d : {"a", "b", "c"}) fs::create_directories(root / d);
  write_file_atomic(root / "b" / "me.glb", "other bytes");
  write_file_atomic(root / "c" / "me.glb", "my bytes");
  const std::string record = character_record(root / "c" / "me.glb");
  EXPECT_EQ(record, "me.glb#fnv1a=" + hex(fnv1a("my bytes")));
  EXPECT_EQ(record_hash(record), hex(fnv1a("my bytes")));
  EXPECT_EQ(record_hash("me.glb"), "");
  EXPECT_EQ(locate_character(record, {root / "a", root / "b", root / "c"}), root / "c" / "me.glb");
  EXPECT_EQ(locate_character(record, {root / "a", root / "b"}), std::nullopt);
  EXPECT_EQ(locate_character("me.glb", {root / "c"}), std::nullopt);  // no hash: nothing to match
}

// Lists from flags and configs: items without the blanks around them, empty
// ones dropped, so a YAML value folded over lines names the same targets.
TEST(Text, ListItemsAreTrimmedAndEmptyOnesDropped) {
  EXPECT_EQ(split_commas("a,b"), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(split_commas(" a , b\n,\tc+d ,, \n"), (std::vector<std::string>{"a", "b", "c+d"}));
  EXPECT_EQ(split_on(" x + y+z ", '+'), (std::vector<std::string>{"x", "y", "z"}));
  EXPECT_EQ(split_commas("in side"), (std::vector<std::string>{"in side"})) << "inner blanks are the item's";
  EXPECT_TRUE(split_commas("").empty());
  EXPECT_TRUE(split_commas(" , \n ,").empty());
}

TEST(Rng, SameSeedSameStreamSameDraws) {
  Rng a(42, 7), b(42, 7), c(42, 8), d(43, 7);
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    EXPECT_NE(x, c.next_u64());
    EXPECT_NE(x, d.next_u64());
  }
}

TEST(Rng, UniformAndNormalHaveTheRightMoments) {
  Rng r(1);
  double su = 0, sn = 0, sn2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double z = r.normal();
    sn += z;
    sn2 += z * z;
  }
  EXPECT_NEAR(su / n, 0.5, 0.005);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.01);
}

TEST(Rng, ShuffleIsAUniformPermutationFixedBySeed) {
  // Each of the 6 orders of 3 items about equally often, and one seed one order.
  std::map<std::vector<int>, int> seen;
  Rng r(5);
  for (int i = 0; i < 60000; ++i) {
    std::vector<int> v{0, 1, 2};
    r.shuffle(v);
    ++seen[v];
  }
  ASSERT_EQ(seen.size(), 6u);
  for (const auto& [order, count] : seen) EXPECT_NEAR(count, 10000, 400);
  std::vector<int> a(50), b;
  std::iota(a.begin(), a.end(), 0);
  b = a;
  Rng(9, 3).shuffle(a);
  Rng(9, 3).shuffle(b);
  EXPECT_EQ(a, b);
  std::vector<int> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < 50; ++i) EXPECT_EQ(sorted[size_t(i)], i);
}

TEST(Check, ABrokenInvariantIsAnInternalErrorNamingTheCodeNotAUserError) {
  const int line = __LINE__ + 2;
  try {
    FXR_CHECK(1 + 1 == 3);
    FAIL() << "no throw";
  } catch (const Error&) {
    FAIL() << "a broken invariant must not look like bad input";
  } catch (const InternalError& e) {
    EXPECT_NE(std::string(e.what()).find("test_core.cpp:" + std::to_string(line) + ": check failed: 1 + 1 == 3"),
              std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(FXR_CHECK(2 + 2 == 4));
}

TEST(WorkerPool, EveryItemRunsOnceOnAWorkerAndTheFirstErrorStopsTheRest) {
  WorkerPool pool(3);
  ASSERT_EQ(pool.threads(), 3u);
  std::vector<int> runs(1000, 0);
  std::vector<size_t> per_worker(pool.threads(), 0);  // each worker writes only its own slot
  pool.parallel_for(runs.size(), [&](size_t i, unsigned worker) {
    ASSERT_LT(worker, pool.threads());
    ++runs[i];
    ++per_worker[worker];
  });
  for (int r : runs) ASSERT_EQ(r, 1);
  EXPECT_EQ(std::accumulate(per_worker.begin(), per_worker.end(), size_t{0}), runs.size());
  std::atomic<size_t> started{0};
  std::atomic<bool> thrown{false};
  EXPECT_THROW(pool.parallel_for(100000,
                                 [&](size_t i) {
                                   ++started;
                                   if (i == 10) {
                                     thrown = true;
                                     throw Error("item 10");
                                   }
                                   // Once item 10 throws, the others take long enough (1 s for
                                   // all that are left) that a thrower descheduled on a loaded
                                   // machine still records its error before they run out.
                                   if (thrown) std::this_thread::sleep_for(std::chrono::microseconds(20));
                                 }),
               Error);
  EXPECT_LT(started.load(), 100000u) << "items after the error are not handed out";
  pool.parallel_for(5, [&](size_t i) { runs[i] = 7; });  // the pool works after an error
  EXPECT_EQ(runs[4], 7);
  // Not re-entrant: a call from inside a job is a bug, reported as one.
  EXPECT_THROW(pool.parallel_for(4, [&](size_t) { pool.parallel_for(2, [](size_t) {}); }), InternalError);
  pool.parallel_for(5, [&](size_t i) { runs[i] = 8; });
  EXPECT_EQ(runs[4], 8);
}

// Datagen runs OpenCV on one thread inside its workers: the blur and the
// JPEG round trip must give the same bytes as OpenCV's pool does (an image
// large enough for OpenCV to split it).
TEST(OpenCvOneThread, BlurAndJpegGiveTheSameBytesAsOpenCvsPool) {
  Image img;
  img.width = img.height = 1024;
  img.rgb.resize(size_t(3) * 1024 * 1024);
  Rng rng(5);
  for (uint8_t& v : img.rgb) v = static_cast<uint8_t>(rng.next_u64() & 0xFF);
  auto look = [](Image i) {
    blur(i, 1.3);
    jpeg_roundtrip(i, 70);
    return i.rgb;
  };
  const std::vector<uint8_t> pooled = look(img);
  std::vector<uint8_t> one;
  {
    const OpenCvOneThread guard;
    one = look(img);
  }
  EXPECT_NE(pooled, img.rgb);  // the look changed the image
  EXPECT_EQ(one, pooled);
  EXPECT_EQ(look(img), pooled);  // and after the guard
}

TEST(AtomicFile, WritesAndReplacesWithoutLeftovers) {
  const auto dir = test::tmp_dir() / "atomic";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  write_file_atomic(dir / "a.txt", "first");
  write_file_atomic(dir / "a.txt", "second");
  EXPECT_EQ(read_file(dir / "a.txt"), "second");
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1) << "temporary file left behind";
}

TEST(FileLock, OneHolderAtATimeAndReleasedWithTheObject) {
  const auto file = fxr::test::tmp_dir() / "lock-test";
  {
    const fxr::FileLock a(file, "test run");
    // flock locks an open file: a second open, even in this process, is refused.
    EXPECT_EQ(fxr::test::error_of([&] { fxr::FileLock b(file, "test run"); }),
              file.parent_path().string() + ": in use by another test run");
  }
  EXPECT_EQ(fxr::test::error_of([&] { fxr::FileLock b(file, "test run"); }), "no error");
  EXPECT_EQ(fxr::test::error_of([&] { fxr::FileLock b("/nonexistent-dir/lock", "test run"); }),
            "cannot lock /nonexistent-dir/lock: No such file or directory");
}

TEST(AtomicFile, MissingDirectoryIsAnErrorNamingThePath) {
  try {
    write_file_atomic("/nonexistent-fxr-dir/x.bin", "data");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-fxr-dir/x.bin"), std::string::npos) << e.what();
  }
  EXPECT_THROW(check_writable("/nonexistent-fxr-dir/x.bin"), Error);
  EXPECT_THROW(read_file("/nonexistent-fxr-dir/x.bin"), Error);
}

TEST(YamlMap, UnknownKeysAndWrongTypesAreErrorsWithTheirPath) {
  const auto file = test::tmp_dir() / "strict.yaml";
  std::ofstream(file) << "camera:\n  fov_y_dge: 12\n";
  YamlMap root = YamlMap::load(file);
  YamlMap cam = root.map("camera");
  double fov = 0;
  cam.get("fov_y_deg", fov);
  try {
    cam.finish();
    FAIL() << "unknown key accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "strict.yaml.camera: unknown key 'fov_y_dge' (line 2)");
  }
  std::ofstream(file) << "width: wide\n";
  YamlMap bad = YamlMap::load(file);
  int w = 0;
  EXPECT_THROW(bad.get("width", w), Error);
}

}  // namespace
}  // namespace fxr

namespace fxr {

// The loss-curve chart draws each curve in its colour, inside the plot, and
// refuses a log scale it cannot draw.
TEST(LineChart, DrawsCurvesInTheirColoursAndRejectsNonPositiveLogValues) {
  const Curve red{"a", {1, 2, 3}, {0.05, 0.045, 0.042}, {230, 20, 20}, false};
  const Curve blue{"b", {1, 2, 3}, {0.06, 0.05, 0.049}, {20, 20, 230}, true};
  const Image img = line_chart({red, blue}, "t", "epoch", "loss", true, 600, 400);
  ASSERT_EQ(img.width, 600);
  ASSERT_EQ(img.height, 400);
  size_t reds = 0, blues = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const uint8_t* p = img.at(x, y);
      reds += p[0] == 230 && p[1] == 20 && p[2] == 20;
      blues += p[0] == 20 && p[1] == 20 && p[2] == 230;
    }
  EXPECT_GT(reds, 200u);
  EXPECT_GT(blues, 100u);
  EXPECT_LT(blues, reds);  // dashed: fewer pixels
  const Curve bad{"c", {1}, {0.0}, {0, 0, 0}, false};
  EXPECT_NE(test::error_of([&] { line_chart({bad}, "t", "x", "y", true); }).find("needs y > 0"), std::string::npos);
  EXPECT_EQ(fnv1a(""), 0xcbf29ce484222325ULL);  // the standard offset basis
  EXPECT_EQ(hex(fnv1a("a")), "af63dc4c8601ec8c");
}

}  // namespace fxr
