#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

TEST(PlotCommandTest, DrawsCurvesOfRunFoldersAsPng) {
  const auto base = std::filesystem::temp_directory_path() / ("bpql_cli_plot_" + std::to_string(getpid()));
  for (const char* algo : {"bpql", "normal-sac"}) {
    const CliRun r = Cli(std::string("train --algo ") + algo + " --obs-delay 2 --steps 200 --warmup 50 "
                         "--update-after 50 --eval-every 100 --eval-episodes 1 --hidden 8 --batch 8 --quiet --out " +
                         (base / algo).string());
    ASSERT_EQ(r.status, 0) << r.output;
  }
  const auto png = base / "curves.png";
  const CliRun r = Cli("plot --out " + png.string() + " " + (base / "bpql").string() + " " + (base / "normal-sac").string());
  ASSERT_EQ(r.status, 0) << r.output;
  FILE* f = std::fopen(png.string().c_str(), "rb");
  ASSERT_NE(f, nullptr);
  unsigned char magic[4] = {0, 0, 0, 0};
  EXPECT_EQ(std::fread(magic, 1, 4, f), 4u);
  std::fclose(f);
  EXPECT_EQ(magic[1], 'P');
  EXPECT_EQ(magic[2], 'N');
  EXPECT_EQ(magic[3], 'G');
  const CliRun bad = Cli("plot " + (base / "missing").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("missing"), std::string::npos) << bad.output;
  std::filesystem::remove_all(base);
}

}  // namespace
