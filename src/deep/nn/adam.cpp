// Adam (Kingma and Ba 2015) over a network's flat parameter vector, and its file format
// (BPQLADM1).
#include "bpql/deep/nn/mlp.hpp"

#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>

#include <fmt/format.h>

#include "bpql/deep/nn/parallel.hpp"
#include "nn/raw_io.hpp"

namespace bpql::deep {

using raw_io::FirstNonFinite;
using raw_io::ReadRaw;
using raw_io::WriteRaw;

namespace {
constexpr char kAdamMagic[8] = {'B', 'P', 'Q', 'L', 'A', 'D', 'M', '1'};
}  // namespace

Adam::Adam(int n, float lr, float beta1, float beta2, float eps)
    : lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps), m_(Vector::Zero(n)), v_(Vector::Zero(n)) {}

void Adam::Step(Vector& params, const Vector& grad) {
  ++t_;
  const float bc1 = 1.0f - std::pow(beta1_, static_cast<float>(t_));
  const float bc2 = 1.0f - std::pow(beta2_, static_cast<float>(t_));
  const float step = lr_ / bc1;
  const float inv_sqrt_bc2 = 1.0f / std::sqrt(bc2);
  // Entry-wise, so any split gives the same result; with two threads each takes half (the
  // step streams five vectors, so both cores' caches and load ports help).
  const Eigen::Index n = params.size();
  const bool split = UsableThreads(threads_) >= 2 && n >= 8192;
  const Eigen::Index half = split ? (n / 2 + 15) / 16 * 16 : 0;
  auto part = [&](int p) {
    const Eigen::Index begin = p == 0 ? 0 : half, count = p == 0 ? half : n - half;
    if (count == 0) return;
    auto m = m_.segment(begin, count), v = v_.segment(begin, count);
    const auto g = grad.segment(begin, count);
    m = beta1_ * m + (1.0f - beta1_) * g;
    v = beta2_ * v + (1.0f - beta2_) * g.cwiseAbs2();
    params.segment(begin, count).array() -= step * m.array() / (v.array().sqrt() * inv_sqrt_bc2 + eps_);
  };
  if (split)
    RunInTwoParts(threads_, part);
  else
    part(1);
}

Status Adam::Save(std::ostream& out) const {
  if (FirstNonFinite(m_) >= 0 || FirstNonFinite(v_) >= 0)
    return Status::NonFinite("optimiser: a moment estimate is not finite");
  WriteRaw(out, kAdamMagic, 8);
  const std::int64_t t = t_, n = m_.size();
  WriteRaw(out, &t, 1);
  WriteRaw(out, &n, 1);
  WriteRaw(out, m_.data(), static_cast<std::size_t>(n));
  WriteRaw(out, v_.data(), static_cast<std::size_t>(n));
  return out ? Status::Ok() : Status::IoError("optimiser: write failed");
}

Status Adam::Load(std::istream& in) {
  char magic[8];
  if (!ReadRaw(in, magic, 8) || std::memcmp(magic, kAdamMagic, 8) != 0)
    return Status::InvalidArgument("optimiser: not a BPQLADM1 record");
  std::int64_t t = 0, n = 0;
  if (!ReadRaw(in, &t, 1) || !ReadRaw(in, &n, 1) || n != m_.size())
    return Status::InvalidArgument("optimiser: size does not match the network");
  if (t < 0) return Status::InvalidArgument(fmt::format("optimiser: step count {} is negative", t));
  // Read aside, so that a refused record leaves this optimiser as it was.
  Vector m(m_.size()), v(v_.size());
  if (!ReadRaw(in, m.data(), static_cast<std::size_t>(n)) || !ReadRaw(in, v.data(), static_cast<std::size_t>(n)))
    return Status::InvalidArgument("optimiser: record is truncated");
  if (FirstNonFinite(m) >= 0 || FirstNonFinite(v) >= 0 || (v.array() < 0).any())
    return Status::InvalidArgument("optimiser: a moment estimate is not finite (or a second moment is negative)");
  t_ = static_cast<long>(t);
  m_ = std::move(m);
  v_ = std::move(v);
  return Status::Ok();
}

}  // namespace bpql::deep
