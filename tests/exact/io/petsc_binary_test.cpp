#include "bpql/io/petsc_binary.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "bpql/solvers/policy_iteration.hpp"
#include "petsc_binary_bytes.hpp"

namespace bpql {
namespace {

namespace fs = std::filesystem;

std::string FromHex(const std::string& hex) {
  std::string bytes;
  for (std::size_t k = 0; k + 1 < hex.size(); k += 2) bytes.push_back(static_cast<char>(std::stoi(hex.substr(k, 2), nullptr, 16)));
  return bytes;
}

// Files written by PETSc 3.18 itself (Debian libpetsc64-real3.18: 64-bit PetscInt), with
// MatView on a binary viewer: a 6 x 3 AIJ matrix (madupite's P for n = 3, m = 2), a 3 x 2
// dense matrix in the default format (AIJ form, every entry stored) and the same dense
// matrix under PETSC_VIEWER_NATIVE (nz = -1, values row by row). The matrices were
//   P = [[.5 .5 0] [0 1 0] [.25 0 .75] [0 0 1] [1 0 0] [.125 .375 .5]],  g = [[1 -2] [0 3.5] [.25 0]].
const char* kPetscP64 =
    "0000000000127b5000000000000000060000000000000003000000000000000a000000000000000200000000000000010000000000000002"
    "0000000000000001000000000000000100000000000000030000000000000000000000000000000100000000000000010000000000000000"
    "0000000000000002000000000000000200000000000000000000000000000000000000000000000100000000000000023fe0000000000000"
    "3fe00000000000003ff00000000000003fd00000000000003fe80000000000003ff00000000000003ff00000000000003fc0000000000000"
    "3fd80000000000003fe0000000000000";
const char* kPetscG64 =
    "0000000000127b50000000000000000300000000000000020000000000000006000000000000000200000000000000020000000000000002"
    "0000000000000000000000000000000100000000000000000000000000000001000000000000000000000000000000013ff0000000000000"
    "c0000000000000000000000000000000400c0000000000003fd00000000000000000000000000000";
const char* kPetscG64Native =
    "0000000000127b5000000000000000030000000000000002ffffffffffffffff3ff0000000000000c0000000000000000000000000000000"
    "400c0000000000003fd00000000000000000000000000000";

class PetscBinaryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("bpql_petsc_binary_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& bytes) const {
    std::ofstream(dir_ / name, std::ios::binary) << bytes;
    return Path(name);
  }
  std::string Read(const std::string& name) const {
    std::ifstream in(dir_ / name, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  // Exports the augmented MDP of `delay` and reads it back as a plain MDP.
  void ExportAndRead(const FiniteMdp& mdp, int delay, PetscIntBits bits, MadupiteMode read_mode, FiniteMdp* back) {
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, delay, &space).ok());
    StagedOutputs outputs;
    ASSERT_TRUE(StageMadupiteFiles(&outputs, Path("P.bin"), Path("g.bin"), mdp, space, MadupiteMode::kMaxReward, bits, 0)
                    .ok());
    ASSERT_TRUE(outputs.Commit().ok());
    const Status read = ReadMadupiteMdp(Path("P.bin"), Path("g.bin"), read_mode, mdp.discount, 0, back);
    ASSERT_TRUE(read.ok()) << read.message();
  }
  fs::path dir_;
};

void ExpectSameMdp(const FiniteMdp& a, const FiniteMdp& b) {
  ASSERT_EQ(a.num_states, b.num_states);
  ASSERT_EQ(a.num_actions, b.num_actions);
  EXPECT_EQ(a.discount, b.discount);
  for (int k = 0; k < a.num_actions; ++k) {
    const auto& p = a.P(k);
    const auto& q = b.P(k);
    ASSERT_EQ(p.nonZeros(), q.nonZeros()) << "action " << k;
    EXPECT_EQ(0, std::memcmp(p.outerIndexPtr(), q.outerIndexPtr(), sizeof(int) * (a.num_states + 1)));
    EXPECT_EQ(0, std::memcmp(p.innerIndexPtr(), q.innerIndexPtr(), sizeof(int) * p.nonZeros()));
    EXPECT_EQ(0, std::memcmp(p.valuePtr(), q.valuePtr(), sizeof(double) * p.nonZeros()));  // bit for bit
  }
  EXPECT_EQ(0, std::memcmp(a.rewards.data(), b.rewards.data(), sizeof(double) * a.rewards.size()));
  EXPECT_EQ(0, std::memcmp(a.initial.data(), b.initial.data(), sizeof(double) * a.initial.size()));
}

TEST_F(PetscBinaryTest, MdpRoundTripIsBitForBitAtBothWidths) {
  FiniteMdp garnet;
  ASSERT_TRUE(MakeGarnet(9, 3, 4, 17, 0.93, &garnet).ok());
  for (PetscIntBits bits : {PetscIntBits::k32, PetscIntBits::k64}) {
    FiniteMdp back;
    ExportAndRead(garnet, 0, bits, MadupiteMode::kMaxReward, &back);
    ExpectSameMdp(garnet, back);
    // The width is read back from the file: 4 header PetscInts, then n·m row counts, ...
    PetscBinaryMatrix p;
    ASSERT_TRUE(ReadPetscBinaryMatrix(Path("P.bin"), 0, &p).ok());
    EXPECT_EQ(p.int_bits, bits);
    EXPECT_EQ(p.rows, 27);
    EXPECT_EQ(p.cols, 9);
    // mincost reads the same g as costs: the rewards come back negated, exactly.
    FiniteMdp costs;
    ASSERT_TRUE(ReadMadupiteMdp(Path("P.bin"), Path("g.bin"), MadupiteMode::kMinCost, 0.93, 0, &costs).ok());
    EXPECT_EQ((costs.rewards + garnet.rewards).cwiseAbs().maxCoeff(), 0.0);
  }
  for (const std::string& toy : ToyMdpNames()) {
    SCOPED_TRACE(toy);
    FiniteMdp mdp, back;
    ASSERT_TRUE(MakeToyMdp(toy, 0.8, &mdp).ok());
    mdp.initial = Eigen::VectorXd::Constant(mdp.num_states, 1.0 / mdp.num_states);  // the files carry no initial law
    ExportAndRead(mdp, 0, PetscIntBits::k32, MadupiteMode::kMaxReward, &back);
    ExpectSameMdp(mdp, back);
  }
}

TEST_F(PetscBinaryTest, ParseThenWriteGivesTheSameBytes) {
  FiniteMdp garnet;
  ASSERT_TRUE(MakeGarnet(5, 2, 3, 4, 0.9, &garnet).ok());
  FiniteMdp unused;
  ExportAndRead(garnet, 1, PetscIntBits::k64, MadupiteMode::kMaxReward, &unused);
  for (const char* name : {"P.bin", "g.bin"}) {
    const std::string bytes = Read(name);
    PetscBinaryMatrix m;
    ASSERT_TRUE(ParsePetscBinaryMatrix(bytes, name, 0, &m).ok());
    std::string again;
    ASSERT_TRUE(PetscBinaryMatrixBytes(m, &again).ok());
    EXPECT_EQ(again, bytes) << name;
    m.int_bits = PetscIntBits::k32;  // the same matrix at the other width: 4 bytes less per PetscInt
    std::string narrow;
    ASSERT_TRUE(PetscBinaryMatrixBytes(m, &narrow).ok());
    const std::size_t ints = 4 + m.rows + m.columns.size();
    EXPECT_EQ(narrow.size() + 4 * ints, bytes.size());
    PetscBinaryMatrix n32;
    ASSERT_TRUE(ParsePetscBinaryMatrix(narrow, name, 0, &n32).ok());
    EXPECT_EQ(n32.int_bits, PetscIntBits::k32);
    EXPECT_EQ(n32.row_starts, m.row_starts);
    EXPECT_EQ(n32.columns, m.columns);
    EXPECT_EQ(n32.values, m.values);
  }
}

// What PETSc itself wrote is read as the matrices it was given, in all three forms.
TEST_F(PetscBinaryTest, ReadsWhatPetscWrites) {
  const Eigen::MatrixXd p_expected = (Eigen::MatrixXd(6, 3) << 0.5, 0.5, 0, 0, 1, 0, 0.25, 0, 0.75, 0, 0, 1, 1, 0, 0,
                                      0.125, 0.375, 0.5).finished();
  const Eigen::MatrixXd g_expected = (Eigen::MatrixXd(3, 2) << 1, -2, 0, 3.5, 0.25, 0).finished();
  auto dense = [](const PetscBinaryMatrix& m) {
    Eigen::MatrixXd out = Eigen::MatrixXd::Zero(m.rows, m.cols);
    for (std::int64_t r = 0; r < m.rows; ++r)
      for (std::int64_t k = m.row_starts[r]; k < m.row_starts[r + 1]; ++k) out(r, m.columns[k]) = m.values[k];
    return out;
  };
  PetscBinaryMatrix p, g, native;
  ASSERT_TRUE(ParsePetscBinaryMatrix(FromHex(kPetscP64), "P64", 0, &p).ok());
  ASSERT_TRUE(ParsePetscBinaryMatrix(FromHex(kPetscG64), "g64", 0, &g).ok());
  ASSERT_TRUE(ParsePetscBinaryMatrix(FromHex(kPetscG64Native), "g64native", 0, &native).ok());
  EXPECT_EQ(p.int_bits, PetscIntBits::k64);
  EXPECT_EQ(p.columns.size(), 10u);
  EXPECT_EQ(dense(p), p_expected);
  EXPECT_EQ(g.columns.size(), 6u);  // the zeros are stored
  EXPECT_EQ(dense(g), g_expected);
  EXPECT_TRUE(native.dense_form);
  EXPECT_EQ(dense(native), g_expected);
  // As madupite's MDP (n = 3, m = 2): P_a(s, .) is row s·m + a.
  const std::string pp = Write("P.bin", FromHex(kPetscP64));
  for (const std::string& gg : {Write("g.bin", FromHex(kPetscG64)), Write("gn.bin", FromHex(kPetscG64Native))}) {
    FiniteMdp mdp;
    const Status read = ReadMadupiteMdp(pp, gg, MadupiteMode::kMinCost, 0.5, 0, &mdp);
    ASSERT_TRUE(read.ok()) << read.message();
    ASSERT_EQ(mdp.num_states, 3);
    ASSERT_EQ(mdp.num_actions, 2);
    for (int s = 0; s < 3; ++s)
      for (int a = 0; a < 2; ++a) {
        EXPECT_EQ(Eigen::RowVectorXd(Eigen::MatrixXd(mdp.P(a)).row(s)), p_expected.row(s * 2 + a)) << s << a;
        EXPECT_EQ(mdp.rewards(s, a), -g_expected(s, a));
      }
    EXPECT_EQ(mdp.P(0).nonZeros() + mdp.P(1).nonZeros(), 10);  // zeros are no successors
  }
}

// Every malformed file: one line naming the file and the offending entry, nothing allocated
// from a header the file's length does not back.
TEST_F(PetscBinaryTest, MalformedFilesAreRefusedNamingTheEntry) {
  FiniteMdp garnet;
  ASSERT_TRUE(MakeGarnet(3, 2, 2, 1, 0.9, &garnet).ok());
  FiniteMdp unused;
  ExportAndRead(garnet, 0, PetscIntBits::k32, MadupiteMode::kMaxReward, &unused);
  const std::string good = Read("P.bin");  // 32-bit: header 16, 6 counts, 12 columns, 12 values
  const std::size_t counts = 16, columns = counts + 6 * 4, values = columns + 12 * 4;
  const auto put32 = bpql::testing::WithBigEndian32;
  const auto put_double = bpql::testing::WithBigEndianDouble;
  struct Case {
    const char* name;
    std::string bytes;
    const char* expect;
  };
  const std::vector<Case> cases = {
      {"empty", "", "not a PETSc binary Mat"},
      {"truncated", good.substr(0, good.size() - 3), "truncated"},
      {"trailing", good + "x", "trailing bytes"},
      {"short header", good.substr(0, 10), "shorter than a header"},
      {"class id", put32(good, 0, 1211215), "not MAT_FILE_CLASSID"},
      {"vec", put32(good, 0, 1211214), "PETSc Vec"},
      {"negative rows", put32(good, 4, static_cast<std::uint32_t>(-6)), "rows -6 is negative"},
      {"huge nonzeros", put32(good, 12, 2000000000), "implies"},
      {"negative count", put32(put32(good, counts, static_cast<std::uint32_t>(-1)), counts + 4, 5), "row 0: entry count -1"},
      {"counts sum", put32(good, counts + 4, 1), "add up to"},
      {"column range", put32(good, columns + 4, 3), "row 0, entry 1: column 3 is out of range 0..2"},
      {"column order", put32(good, columns + 4, 0), "must increase"},
      {"nan", put_double(good, values + 8, std::nan("")), "row 0, column"},
      {"infinite", put_double(good, values, std::numeric_limits<double>::infinity()), "not finite"},
      {"negative probability", put_double(put_double(good, values, -0.5), values + 8, 1.5), "probability -0.5 is negative"},
      {"not stochastic", put_double(good, values, 0.25), "sum to"},
  };
  const std::string g = Path("g.bin");
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = Write("bad.bin", c.bytes);
    FiniteMdp mdp;
    const Status s = ReadMadupiteMdp(path, g, MadupiteMode::kMaxReward, 0.9, 0, &mdp);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(s.message().rfind(path + ": ", 0), 0u) << s.message();
    EXPECT_NE(s.message().find(c.expect), std::string::npos) << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
  }
  // A 64-bit header claiming 10^12 nonzeros in a 40-byte file: refused by its length.
  std::string huge = FromHex("0000000000127b50000000000000000a000000000000000a000000e8d4a51000");
  huge += std::string(8, '\0');
  PetscBinaryMatrix m;
  const Status s = ParsePetscBinaryMatrix(huge, "huge.bin", 0, &m);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("1000000000000 nonzeros, 64-bit PetscInt) implies"), std::string::npos) << s.message();
  EXPECT_TRUE(m.columns.empty());
  // Shapes of madupite's layout: P must be (n·m) x n, g n x m.
  const std::string p = Path("P.bin");
  FiniteMdp mdp;
  Status shape = ReadMadupiteMdp(g, g, MadupiteMode::kMaxReward, 0.9, 0, &mdp);  // g as P: 3 x 2
  EXPECT_NE(shape.message().find("(n·m) x n"), std::string::npos) << shape.message();
  shape = ReadMadupiteMdp(p, p, MadupiteMode::kMaxReward, 0.9, 0, &mdp);  // P as g: 6 x 3
  EXPECT_NE(shape.message().find("must be n x m = 3 x 2"), std::string::npos) << shape.message();
  shape = ReadMadupiteMdp(p, g, MadupiteMode::kMaxReward, 1.0, 0, &mdp);
  EXPECT_NE(shape.message().find("--discount"), std::string::npos) << shape.message();
  // The whole MDP's estimate is checked before allocating.
  shape = ReadMadupiteMdp(p, g, MadupiteMode::kMaxReward, 0.9, 64, &mdp);
  EXPECT_EQ(shape.code(), StatusCode::kResourceExhausted) << shape.message();
  // 32-bit indices cannot hold what they cannot hold.
  PetscBinaryMatrix wide;
  wide.rows = std::int64_t{1} << 31;
  wide.cols = 1;
  wide.row_starts.assign(1, 0);
  std::string unused_bytes;
  EXPECT_NE(PetscBinaryMatrixBytes(wide, &unused_bytes).message().find("64-bit"), std::string::npos);
}

// The augmented MDP of a CDMDP, exported, against an independent dense construction from the
// definition (s, a_1..a_d) --a--> (s', a_2..a_d, a) with P_{a_1}(s, s'), R̄ = b(s̄)ᵀR with
// b(s̄) = e_s P_{a_1}...P_{a_d}; and the optimum of the exported MDP is the optimal augmented
// value of the toolkit.
TEST_F(PetscBinaryTest, AugmentedExportIsTheAugmentedMdp) {
  for (int delay : {0, 1, 2, 3}) {
    SCOPED_TRACE(delay);
    FiniteMdp mdp;
    ASSERT_TRUE(MakeGarnet(4, 3, 2, 11 + delay, 0.85, &mdp).ok());
    const int n = 4, m = 3;
    long long windows = 1;
    for (int k = 0; k < delay; ++k) windows *= m;
    const long long j = n * windows;
    std::vector<Eigen::MatrixXd> dense_p;
    for (int a = 0; a < m; ++a) dense_p.emplace_back(Eigen::MatrixXd(mdp.P(a)));
    Eigen::MatrixXd p_ref = Eigen::MatrixXd::Zero(j * m, j), r_ref(j, m);
    for (long long x = 0; x < j; ++x) {
      const int s = static_cast<int>(x / windows);
      std::vector<int> acts(delay);  // a_1 most significant
      long long w = x % windows;
      for (int k = delay - 1; k >= 0; --k) {
        acts[k] = static_cast<int>(w % m);
        w /= m;
      }
      Eigen::RowVectorXd belief = Eigen::RowVectorXd::Unit(n, s);
      for (int k = 0; k < delay; ++k) belief = belief * dense_p[acts[k]];
      for (int a = 0; a < m; ++a) {
        r_ref(x, a) = belief.dot(mdp.rewards.col(a));
        std::vector<int> next(acts.begin() + (delay > 0 ? 1 : 0), acts.end());
        if (delay > 0) next.push_back(a);
        long long next_window = 0;
        for (int b : next) next_window = next_window * m + b;
        const int applied = delay > 0 ? acts[0] : a;
        for (int s2 = 0; s2 < n; ++s2) p_ref(x * m + a, s2 * windows + next_window) = dense_p[applied](s, s2);
      }
    }
    FiniteMdp exported;
    ExportAndRead(mdp, delay, PetscIntBits::k32, MadupiteMode::kMaxReward, &exported);
    PetscBinaryMatrix p_file;
    ASSERT_TRUE(ReadPetscBinaryMatrix(Path("P.bin"), 0, &p_file).ok());
    Eigen::MatrixXd p_dense = Eigen::MatrixXd::Zero(p_file.rows, p_file.cols);
    for (std::int64_t r = 0; r < p_file.rows; ++r)
      for (std::int64_t k = p_file.row_starts[r]; k < p_file.row_starts[r + 1]; ++k)
        p_dense(r, p_file.columns[k]) = p_file.values[k];
    EXPECT_EQ(p_dense, p_ref);  // copies of P's entries: exact
    EXPECT_LE((exported.rewards - r_ref).cwiseAbs().maxCoeff(), 1e-13);
    // madupite's optimum of the exported MDP (here by this toolkit's value iteration on it at
    // delay 0) is the optimal augmented value of the delayed problem.
    AugmentedSpace plain, augmented;
    ASSERT_TRUE(AugmentedSpace::Create(exported.num_states, m, 0, &plain).ok());
    ASSERT_TRUE(AugmentedSpace::Create(n, m, delay, &augmented).ok());
    OptimalAugmented of_export, of_cdmdp;
    ASSERT_TRUE(OptimalAugmentedPolicy(exported, plain, 0.0, {}, &of_export).ok());
    ASSERT_TRUE(OptimalAugmentedPolicy(mdp, augmented, 0.0, {}, &of_cdmdp).ok());
    EXPECT_LE((of_export.values - of_cdmdp.values).cwiseAbs().maxCoeff(), 1e-9);
    // With mincost g is written as costs, -R̄.
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(n, m, delay, &space).ok());
    StagedOutputs outputs;
    ASSERT_TRUE(StageMadupiteFiles(&outputs, Path("P.bin"), Path("g.bin"), mdp, space, MadupiteMode::kMinCost,
                                   PetscIntBits::k64, 0)
                    .ok());
    ASSERT_TRUE(outputs.Commit().ok());
    FiniteMdp costs;
    ASSERT_TRUE(ReadMadupiteMdp(Path("P.bin"), Path("g.bin"), MadupiteMode::kMinCost, 0.85, 0, &costs).ok());
    EXPECT_EQ((costs.rewards - exported.rewards).cwiseAbs().maxCoeff(), 0.0);
  }
}

}  // namespace
}  // namespace bpql
