// CheckMjcfFiles (src/deep/envs/mjcf_files.cpp): every file an MJCF model makes MuJoCo open is
// a regular file within the model's cap, checked before MuJoCo sees the model (issue 29: an
// included fifo hung the trainer, an included 300 MB file was read whole).
#include "deep/envs/mjcf_files.hpp"  // private header (src/deep)

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "bpql/deep/envs/mujoco_env.hpp"

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;

class MjcfFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("bpql_mjcf_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "assets");
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Put(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }
  Status Check(const std::string& text, std::vector<std::string>* files = nullptr, std::uint64_t cap = 1 << 20) {
    const std::string model = Put("model.xml", text);
    return CheckMjcfFiles(model, text, cap, files);
  }
  fs::path dir_;
};

TEST_F(MjcfFilesTest, IncludesAndAssetsAreFoundAsMujocoResolvesThem) {
  Put("part.xml", "<mujoco><include file='inner.xml'/></mujoco>");
  Put("inner.xml", "<mujoco><asset><mesh file=\"m.stl\"/></asset></mujoco>");
  Put("assets/m.stl", "solid");
  Put("assets/t.png", "png");
  Put("sky.png", "png");
  std::vector<std::string> files;
  const Status st = Check(
      "<mujoco><compiler meshdir='assets' texturedir=\"assets\"/>"
      "<!-- <include file='commented-out.xml'/> -->"
      "<include file=\"part.xml\"/><asset><texture file='t.png'/>"
      "<texture fileright='../sky.png'/></asset></mujoco>",
      &files);
  ASSERT_TRUE(st.ok()) << st.message();
  const std::vector<std::string> expected = {(dir_ / "assets" / "t.png").string(), (dir_ / "sky.png").string(),
                                             (dir_ / "part.xml").string(), (dir_ / "inner.xml").string(),
                                             (dir_ / "assets" / "m.stl").string()};
  std::vector<std::string> sorted = files, want = expected;
  std::sort(sorted.begin(), sorted.end());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(sorted, want);
}

TEST_F(MjcfFilesTest, AFifoADeviceOrAFolderIsRefusedAtOnceNamingTheElement) {
  ASSERT_EQ(::mkfifo((dir_ / "pipe.xml").c_str(), 0644), 0);
  ASSERT_EQ(::mkfifo((dir_ / "assets" / "pipe.stl").c_str(), 0644), 0);
  const auto start = std::chrono::steady_clock::now();
  for (const auto& [model, says] : std::vector<std::pair<std::string, std::string>>{
           {"<mujoco><include file='pipe.xml'/></mujoco>", "<include file=\"pipe.xml\">"},
           {"<mujoco><compiler meshdir='assets'/><asset><mesh file='pipe.stl'/></asset></mujoco>",
            "<mesh file=\"pipe.stl\">"},
           {"<mujoco><asset><hfield file='/dev/zero'/></asset></mujoco>", "<hfield file=\"/dev/zero\">"},
           {"<mujoco><include file='assets'/></mujoco>", "is not a regular file"},
           {"<mujoco><include file='missing.xml'/></mujoco>", "cannot be read"}}) {
    const Status st = Check(model);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << model;
    EXPECT_NE(st.message().find(says), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("model.xml"), std::string::npos) << st.message();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5)) << "a fifo was opened and waited on";
}

TEST_F(MjcfFilesTest, TheModelAndEverythingItNamesShareOneCap) {
  // A 300 MB include (sparse: no disk used) is refused by its size, before it is read.
  { std::ofstream(dir_ / "huge.xml"); }
  fs::resize_file(dir_ / "huge.xml", 300u << 20);
  Status st = Check("<mujoco><include file='huge.xml'/></mujoco>", nullptr, kMaxMujocoModelBytes);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("more than"), std::string::npos) << st.message();
  // Two meshes each within the cap but not together.
  Put("a.stl", std::string(600, 'a'));
  Put("b.stl", std::string(600, 'b'));
  st = Check("<mujoco><asset><mesh file='a.stl'/><mesh file='b.stl'/></asset></mujoco>", nullptr, 1100);
  EXPECT_NE(st.message().find("b.stl"), std::string::npos) << st.message();
  // Includes that include themselves stop at 20 levels.
  Put("loop.xml", "<mujoco><include file='loop.xml'/></mujoco>");
  st = Check("<mujoco><include file='loop.xml'/></mujoco>");
  EXPECT_NE(st.message().find("more than 20 levels of includes"), std::string::npos) << st.message();
}

// Through the environment: --model of a model that includes a fifo ends at once with its name.
TEST_F(MjcfFilesTest, MujocoEnvironmentRefusesTheModelBeforeMujocoOpensTheFifo) {
  ASSERT_EQ(::mkfifo((dir_ / "pipe.xml").c_str(), 0644), 0);
  const std::string model = Put("model.xml", "<mujoco model='x'><include file='pipe.xml'/></mujoco>");
  std::unique_ptr<MujocoEnvironment> env;
  const Status st = MujocoEnvironment::Create(MujocoTask::kHopper, model, &env);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("<include file=\"pipe.xml\">: "), std::string::npos) << st.message();
}

}  // namespace
}  // namespace bpql::deep
