// The network file format (src/deep/nn/mlp_files.cpp): round trips, checksums, refusals.
#include "bpql/deep/nn/mlp.hpp"


#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/support/parallel.hpp"
#include "test_util.hpp"

namespace bpql::deep {
namespace {

TEST(MlpTest, SaveLoadRoundTripsAndRejectsGarbage) {
  Rng rng(5);
  Mlp net({3, 7, 2});
  net.InitOrthogonal(rng, 1.0f, 1.0f);
  std::stringstream buffer;
  ASSERT_TRUE(net.Save(buffer).ok());
  Mlp loaded;
  ASSERT_TRUE(loaded.Load(buffer).ok());
  EXPECT_EQ(loaded.sizes(), net.sizes());
  EXPECT_EQ((loaded.params() - net.params()).norm(), 0.0f);

  std::stringstream garbage("not a network at all");
  EXPECT_FALSE(loaded.Load(garbage).ok());
  std::stringstream again;
  ASSERT_TRUE(net.Save(again).ok());
  std::stringstream cut(again.str().substr(0, again.str().size() - 4));
  const Status s = loaded.Load(cut);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("ends"), std::string::npos) << s.message();
}

// Network files carry a checksum and are replaced atomically; damage, a cut and non-finite
// parameters are refused with the file named, and a diverged network is never written.
TEST(MlpTest, NetworkFilesAreChecksummedAndNonFiniteParametersRefused) {
  Rng rng(6);
  Mlp net({3, 5, 2});
  net.InitOrthogonal(rng, 1.0f, 1.0f);
  const std::string path = ::testing::TempDir() + "mlp_test_net_" + std::to_string(::getpid()) + ".bin";
  ASSERT_TRUE(net.SaveFile(path).ok());
  Mlp loaded;
  ASSERT_TRUE(loaded.LoadFile(path).ok());
  EXPECT_EQ((loaded.params() - net.params()).norm(), 0.0f);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::string& b) { std::ofstream(path, std::ios::binary | std::ios::trunc) << b; };
  std::string flipped = bytes;
  flipped[30] ^= 0x10;
  write(flipped);
  Status s = loaded.LoadFile(path);
  EXPECT_NE(s.message().find(path + ": checksum mismatch"), std::string::npos) << s.message();
  write(bytes.substr(0, bytes.size() / 2));
  s = loaded.LoadFile(path);
  EXPECT_EQ(s.message().rfind(path + ": ", 0), 0u) << s.message();
  EXPECT_FALSE(s.ok());
  // A NaN parameter in a stream (no checksum involved) is refused by Load itself.
  Mlp bad = net;
  bad.params()[4] = std::nanf("");
  std::stringstream raw;
  ASSERT_TRUE(net.Save(raw).ok());
  std::string text = raw.str();
  const float nan = std::nanf("");
  std::memcpy(text.data() + 12 + 4 * 3 + 4 * 4, &nan, 4);
  std::stringstream poisoned(text);
  s = loaded.Load(poisoned);
  EXPECT_NE(s.message().find("parameter 4 is nan"), std::string::npos) << s.message();
  // Save refuses a diverged network, and the file already there stays.
  write(bytes);
  s = bad.SaveFile(path);
  EXPECT_EQ(s.code(), StatusCode::kNonFinite);
  EXPECT_NE(s.message().find("parameter 4 is nan"), std::string::npos) << s.message();
  ASSERT_TRUE(loaded.LoadFile(path).ok());
  EXPECT_EQ((loaded.params() - net.params()).norm(), 0.0f);
  // Layer sizes that need more parameters than the file holds are refused before allocating.
  std::string huge = raw.str();
  const std::int32_t big = 1 << 20;
  std::memcpy(huge.data() + 12, &big, 4);
  std::memcpy(huge.data() + 16, &big, 4);
  std::stringstream huge_stream(huge);
  s = loaded.Load(huge_stream, huge.size());
  // Refused from the sizes alone (by the size check or the file-length check), before allocating.
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("parameters"), std::string::npos) << s.message();
  std::remove(path.c_str());
}

}  // namespace
}  // namespace bpql::deep
