// The exact side for Python (part of the module bpql._bpql): the finite MDP, the augmented space, the
// `verify` request and its result, and the matrix-free operators, on numpy arrays. The
// Python layer (python/bpql/__init__.py) gives these their documented names and argument
// handling; everything numerical stays here, in the library.
//
// Errors: a Status from the library becomes ValueError (bad input), MemoryError (a request
// refused up front with its estimate) or RuntimeError (a failure while running), with the
// library's one-line message. Results are handed to numpy without a copy: each array views
// the C++ object that owns it, which stays alive as long as the array does.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "bpql/delay/augmented.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/io/mdp_io.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/operators/matrix_free.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/memory.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/verify/aux_delay_verify.hpp"
#include "bpql/verify/verify.hpp"
#include "bpql/verify/verify_request.hpp"
#include "bpql/tabular/learn_settings.hpp"
#include "bpql/verify/verify_settings.hpp"
#include "errors.hpp"
#include "settings.hpp"

namespace py = pybind11;

namespace bpql::python {
namespace {

/// A read-only numpy view of `data` (rows x cols, strides in bytes) kept alive by `owner`.
py::array_t<double> View(const double* data, std::vector<py::ssize_t> shape, std::vector<py::ssize_t> strides,
                         const py::object& owner) {
  py::array_t<double> array(std::move(shape), std::move(strides), data, owner);
  py::detail::array_proxy(array.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return array;
}
py::array_t<double> VectorView(const Eigen::VectorXd& v, const py::object& owner) {
  return View(v.data(), {v.size()}, {static_cast<py::ssize_t>(sizeof(double))}, owner);
}
py::array_t<double> RowMatrixView(const RowMatrix& a, const py::object& owner) {
  const auto s = static_cast<py::ssize_t>(sizeof(double));
  return View(a.data(), {a.rows(), a.cols()}, {a.cols() * s, s}, owner);
}
py::array_t<double> ColMatrixView(const Eigen::MatrixXd& a, const py::object& owner) {
  const auto s = static_cast<py::ssize_t>(sizeof(double));
  return View(a.data(), {a.rows(), a.cols()}, {s, a.rows() * s}, owner);
}

/// The bpql-verify/1 tree as Python objects (dict, list, float, int, bool, str, None).
py::object JsonToPython(const nlohmann::json& value) {
  switch (value.type()) {
    case nlohmann::json::value_t::null: return py::none();
    case nlohmann::json::value_t::boolean: return py::bool_(value.get<bool>());
    case nlohmann::json::value_t::number_integer: return py::int_(value.get<std::int64_t>());
    case nlohmann::json::value_t::number_unsigned: return py::int_(value.get<std::uint64_t>());
    case nlohmann::json::value_t::number_float: return py::float_(value.get<double>());
    case nlohmann::json::value_t::string: return py::str(value.get_ref<const std::string&>());
    case nlohmann::json::value_t::array: {
      py::list list(value.size());
      for (std::size_t i = 0; i < value.size(); ++i) list[i] = JsonToPython(value[i]);
      return list;
    }
    case nlohmann::json::value_t::object: {
      py::dict dict;
      for (const auto& [key, item] : value.items()) dict[py::str(key)] = JsonToPython(item);
      return dict;
    }
    default: return py::none();
  }
}

/// A `verify` result together with the MDP it was computed for (the JSON document needs it).
/// With `aux_delay` given, also the auxiliary-delay objects of `bpql verify --aux-delay n`.
struct PyVerifyResult {
  FiniteMdp mdp;
  VerifyResult result;
  std::optional<AuxDelayResult> aux;
};

/// The document: bpql-verify/1, with the `aux_delay` object of --aux-delay when computed.
nlohmann::json ResultDocument(const PyVerifyResult& self) {
  nlohmann::json doc = VerifyResultToJson(self.mdp, self.result);
  if (self.aux) doc["aux_delay"] = AuxDelayJson(*self.aux);
  return doc;
}

/// Copies a (m, n, n) dense array or m CSR triples into the MDP's sparse transitions; exact
/// zeros are not stored. Sizes are checked before anything is allocated from them.
void SetDenseTransitions(FiniteMdp* mdp, const py::array_t<double, py::array::c_style | py::array::forcecast>& p) {
  if (p.ndim() != 3 || p.shape(1) != p.shape(2))
    throw py::value_error(fmt::format("P: expected an array of shape (m, n, n), got {} dimensions", p.ndim()));
  const auto m = p.shape(0), n = p.shape(1);
  if (m < 1 || n < 1 || m > (1 << 30) || n > (1 << 30))
    throw py::value_error(fmt::format("P: shape ({}, {}, {}) is empty or too large", m, n, n));
  mdp->num_actions = static_cast<int>(m);
  mdp->num_states = static_cast<int>(n);
  mdp->transitions.assign(static_cast<std::size_t>(m), SparseRowMatrix(static_cast<int>(n), static_cast<int>(n)));
  auto view = p.unchecked<3>();
  for (py::ssize_t a = 0; a < m; ++a) {
    std::vector<Eigen::Triplet<double, int>> entries;
    for (py::ssize_t s = 0; s < n; ++s)
      for (py::ssize_t t = 0; t < n; ++t)
        if (view(a, s, t) != 0.0) entries.emplace_back(static_cast<int>(s), static_cast<int>(t), view(a, s, t));
    mdp->transitions[static_cast<std::size_t>(a)].setFromTriplets(entries.begin(), entries.end());
  }
}

void SetSparseTransitions(FiniteMdp* mdp, const std::vector<py::tuple>& csr, int n) {
  mdp->num_actions = static_cast<int>(csr.size());
  mdp->num_states = n;
  mdp->transitions.assign(csr.size(), SparseRowMatrix(n, n));
  for (std::size_t a = 0; a < csr.size(); ++a) {
    auto indptr = csr[a][0].cast<py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>>();
    auto indices = csr[a][1].cast<py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>>();
    auto data = csr[a][2].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (indptr.size() != n + 1 || indices.size() != data.size())
      throw py::value_error(fmt::format("P[{}]: not an n x n CSR matrix with n = {}", a, n));
    std::vector<Eigen::Triplet<double, int>> entries;
    entries.reserve(static_cast<std::size_t>(data.size()));
    auto ip = indptr.unchecked<1>();
    auto ix = indices.unchecked<1>();
    auto dv = data.unchecked<1>();
    for (int s = 0; s < n; ++s) {
      if (ip(s) < 0 || ip(s + 1) < ip(s) || ip(s + 1) > data.size())
        throw py::value_error(fmt::format("P[{}]: row pointer of state {} out of order", a, s));
      for (auto k = ip(s); k < ip(s + 1); ++k) {
        if (ix(k) < 0 || ix(k) >= n)
          throw py::value_error(fmt::format("P[{}]: (state {}, next state {}) is outside 0..{}", a, s, ix(k), n - 1));
        if (dv(k) != 0.0) entries.emplace_back(s, static_cast<int>(ix(k)), dv(k));
      }
    }
    mdp->transitions[a].setFromTriplets(entries.begin(), entries.end());
  }
}

std::shared_ptr<FiniteMdp> MakeMdp(const py::object& p, const py::object& r, double gamma, const py::object& initial,
                                   const std::string& name) {
  auto mdp = std::make_shared<FiniteMdp>();
  mdp->name = name;
  mdp->discount = gamma;
  if (py::isinstance<py::list>(p) || py::isinstance<py::tuple>(p)) {
    auto items = p.cast<std::vector<py::tuple>>();
    if (items.empty()) throw py::value_error("P: needs at least one action");
    auto rr = r.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (rr.ndim() != 2) throw py::value_error("R: expected an array of shape (n, m)");
    SetSparseTransitions(mdp.get(), items, static_cast<int>(rr.shape(0)));
  } else {
    SetDenseTransitions(mdp.get(), p.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>());
  }
  auto rr = r.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
  if (rr.ndim() != 2 || rr.shape(0) != mdp->num_states || rr.shape(1) != mdp->num_actions)
    throw py::value_error(fmt::format("R: expected shape (n, m) = ({}, {}), got {}", mdp->num_states, mdp->num_actions,
                                      rr.ndim() == 2 ? fmt::format("({}, {})", rr.shape(0), rr.shape(1))
                                                     : fmt::format("{} dimensions", rr.ndim())));
  mdp->rewards.resize(mdp->num_states, mdp->num_actions);
  auto rv = rr.unchecked<2>();
  for (int s = 0; s < mdp->num_states; ++s)
    for (int a = 0; a < mdp->num_actions; ++a) mdp->rewards(s, a) = rv(s, a);
  if (initial.is_none()) {
    mdp->initial = Eigen::VectorXd::Constant(mdp->num_states, 1.0 / mdp->num_states);
  } else {
    auto init = initial.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (init.ndim() != 1 || init.size() != mdp->num_states)
      throw py::value_error(fmt::format("initial: expected shape ({},)", mdp->num_states));
    mdp->initial = Eigen::Map<const Eigen::VectorXd>(init.data(), mdp->num_states);
  }
  ThrowIfError(ValidateMdp(*mdp, "bpql.Mdp"));
  return mdp;
}

AugmentedSpace MakeSpace(int n, int m, int delay) {
  AugmentedSpace space;
  ThrowIfError(AugmentedSpace::Create(n, m, delay, &space));
  return space;
}

/// The policy `verify` was given by name (bpql._mdp._policy_spec reads it): "uniform" or
/// "softmax" with its seed and temperature; "" for an array.
struct PolicyName {
  std::string name;
  std::uint64_t seed = 0;
  double temperature = 1.0;
};

/// bpql.verify's core: the keywords are rows of verify's options table (bpql/verify/
/// verify_settings.hpp), read and checked as the command line reads its options; the policy
/// and the weights may instead be arrays.
py::object Verify(const FiniteMdp& mdp, const py::dict& keywords, const PolicyName& policy_name,
                  const py::object& policy_array, const py::object& weights_array) {
  const auto rows = VerifySettingRows();
  VerifySettings settings;
  ApplyKeywords(rows, keywords, "verify", &settings);
  if (!weights_array.is_none()) settings.weights = "array";  // the result names its weights so
  ThrowIfSettingError(rows, CheckOptionRanges(rows, settings));
  ThrowIfSettingError(rows, ResolveVerifySettings(false, &settings));
  // The library's one verify request makes every check, as for the CLI: the options now, the
  // augmented space, engine and memory estimate with the MDP (before the j x m policy is
  // built), the policy and the weights' count last (bpql/verify/verify_request.hpp).
  auto owner = std::make_unique<PyVerifyResult>();
  owner->mdp = mdp;
  VerifyRequest request;
  ThrowIfSettingError(rows, VerifyRequest::Create(settings.options, &request));
  ThrowIfSettingError(rows, request.SetMdp(owner->mdp));
  // aux_delay: refused before any work, as the CLI refuses it (the explicit engine only, the
  // memory estimate of both together).
  if (settings.aux_delay_given)
    ThrowIfSettingError(rows, CheckAuxDelayRequest(request, settings.aux_delay, settings.aux_dense_limit));
  const AugmentedSpace& space = request.space();
  RowMatrix policy;
  if (policy_name.name == "uniform") {
    policy = UniformPolicy(space);
  } else if (policy_name.name == "softmax") {
    if (Status t = CheckSoftmaxTemperature(policy_name.temperature); !t.ok())
      throw py::value_error("policy: " + t.message());
    policy = SoftmaxPolicy(space, policy_name.seed, policy_name.temperature);
  } else {
    auto given = policy_array.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (given.ndim() != 2 || given.shape(0) != space.size() || given.shape(1) != mdp.num_actions)
      throw py::value_error(fmt::format("policy: expected shape (j, m) = ({}, {}) in the augmented index order",
                                        space.size(), mdp.num_actions));
    policy = Eigen::Map<const RowMatrix>(given.data(), space.size(), mdp.num_actions);
  }
  if (!weights_array.is_none()) {
    // The values as ReadWeightsFile checks a weights file's; the count is the request's check.
    auto w = weights_array.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (w.ndim() != 1) throw py::value_error(fmt::format("weights: expected shape (j,) = ({},)", space.size()));
    Eigen::VectorXd weights = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
    double total = 0.0;
    for (Eigen::Index k = 0; k < weights.size(); ++k) {
      const double x = weights[k];
      if (!std::isfinite(x) || x < 0) throw py::value_error(fmt::format("weights[{}] = {} is negative or not finite", k, x));
      total += x;
    }
    if (std::abs(total - 1.0) > 1e-9) throw py::value_error(fmt::format("weights: sum to {}, not 1", total));
    request.set_file_weights(std::move(weights));
  } else if (request.options().weight_kind == WeightKind::kFile) {
    // A file of weights, as `bpql verify --weights FILE` reads it.
    Eigen::VectorXd file_weights;
    ThrowIfError(ReadWeightsFile(settings.weights, space.size(), &file_weights));
    request.set_file_weights(std::move(file_weights));
  }
  ThrowIfSettingError(rows, request.SetPolicy(policy));
  const int aux_delay = settings.aux_delay_given ? settings.aux_delay : -1;
  Status status;
  {
    py::gil_scoped_release release;
    // The request's threads are its own (VerifyOptions::threads): two Python threads verifying
    // at once with different counts do not see each other's.
    status = RunVerify(request, &owner->result);
    if (status.ok() && aux_delay != -1) {
      owner->aux.emplace();
      status = RunAuxDelay(request, owner->result, aux_delay, settings.aux_dense_limit, &*owner->aux);
    }
  }
  ThrowIfError(status);
  return py::cast(std::move(owner));
}

// The operators of one (MDP, delay, policy) as matvecs; Python wraps them in LinearOperators.
struct PyOperators {
  std::shared_ptr<FiniteMdp> mdp;
  RowMatrix policy;
  std::unique_ptr<AugmentedOperators> ops;
};

// The MDPs and the augmented space.
void BindMdp(py::module_& m) {
  py::class_<FiniteMdp, std::shared_ptr<FiniteMdp>>(m, "_Mdp")
      .def_property_readonly("num_states", [](const FiniteMdp& x) { return x.num_states; })
      .def_property_readonly("num_actions", [](const FiniteMdp& x) { return x.num_actions; })
      .def_property_readonly("gamma", [](const FiniteMdp& x) { return x.discount; })
      .def_property_readonly("name", [](const FiniteMdp& x) { return x.name; })
      .def_property_readonly("R", [](py::object self) {
        return ColMatrixView(self.cast<const FiniteMdp&>().rewards, self);
      }, "R (n, m): expected rewards, read-only")
      .def_property_readonly("initial", [](py::object self) {
        return VectorView(self.cast<const FiniteMdp&>().initial, self);
      })
      .def("_csr", [](const FiniteMdp& x, int action) {
        if (action < 0 || action >= x.num_actions) throw py::index_error("action out of range");
        const SparseRowMatrix& p = x.P(action);
        const auto nnz = static_cast<py::ssize_t>(p.nonZeros());
        py::array_t<std::int64_t> indptr(x.num_states + 1), indices(nnz);
        py::array_t<double> data(nnz);
        auto ip = indptr.mutable_unchecked<1>();
        auto ix = indices.mutable_unchecked<1>();
        auto dv = data.mutable_unchecked<1>();
        py::ssize_t k = 0;
        for (int s = 0; s < x.num_states; ++s) {
          ip(s) = k;
          for (SparseRowMatrix::InnerIterator it(p, s); it; ++it, ++k) {
            ix(k) = it.col();
            dv(k) = it.value();
          }
        }
        ip(x.num_states) = k;
        return py::make_tuple(indptr, indices, data);
      }, py::arg("action"))
      .def("save", [](const FiniteMdp& x, const std::string& path) {
        ThrowIfError(WriteFileAtomically(path, MdpToJson(x).dump(1) + "\n"));
      }, py::arg("path"));

  m.def("_make_mdp", &MakeMdp, py::arg("P"), py::arg("R"), py::arg("gamma"), py::arg("initial"), py::arg("name"));
  m.def("_garnet", [](int n, int a, int b, std::uint64_t seed, double gamma) {
    auto mdp = std::make_shared<FiniteMdp>();
    ThrowIfError(EstimateGarnetMemory(n, a, b).Check(0));
    ThrowIfError(MakeGarnet(n, a, b, seed, gamma, mdp.get()));
    return mdp;
  }, py::arg("n"), py::arg("m"), py::arg("branching"), py::arg("seed"), py::arg("gamma"));
  m.def("_toy", [](const std::string& name, double gamma) {
    auto mdp = std::make_shared<FiniteMdp>();
    ThrowIfError(MakeToyMdp(name, gamma, mdp.get()));
    return mdp;
  }, py::arg("name"), py::arg("gamma"));
  m.def("_toy_names", &ToyMdpNames);
  m.def("_load_mdp", [](const std::string& path) {
    auto mdp = std::make_shared<FiniteMdp>();
    ThrowIfError(ReadMdpFile(path, mdp.get()));
    return mdp;
  }, py::arg("path"));

  py::class_<AugmentedSpace>(m, "_AugmentedSpace")
      .def(py::init(&MakeSpace), py::arg("n"), py::arg("m"), py::arg("delay"))
      .def_property_readonly("num_states", &AugmentedSpace::num_states)
      .def_property_readonly("num_actions", &AugmentedSpace::num_actions)
      .def_property_readonly("delay", &AugmentedSpace::delay)
      .def_property_readonly("size", &AugmentedSpace::size)
      .def("index", [](const AugmentedSpace& space, int state, const std::vector<int>& actions) {
        if (state < 0 || state >= space.num_states())
          throw py::value_error(fmt::format("state {} is outside 0..{}", state, space.num_states() - 1));
        if (static_cast<int>(actions.size()) != space.delay())
          throw py::value_error(fmt::format("actions: expected {} pending actions, got {}", space.delay(), actions.size()));
        for (std::size_t k = 0; k < actions.size(); ++k)
          if (actions[k] < 0 || actions[k] >= space.num_actions())
            throw py::value_error(fmt::format("actions[{}] = {} is outside 0..{}", k, actions[k], space.num_actions() - 1));
        return space.Index(state, space.WindowOf(actions));
      }, py::arg("state"), py::arg("actions"))
      .def("decode", [](const AugmentedSpace& space, std::int64_t k) {
        if (k < 0 || k >= space.size())
          throw py::value_error(fmt::format("index {} is outside 0..{}", k, space.size() - 1));
        return py::make_tuple(space.StateOf(k), py::tuple(py::cast(space.ActionsOf(space.WindowOf(k)))));
      }, py::arg("k"));
}

// verify, its arguments and its result.
void BindVerify(py::module_& m) {
  py::class_<PolicyName>(m, "_PolicyName")
      .def(py::init<>())
      .def_readwrite("name", &PolicyName::name)
      .def_readwrite("seed", &PolicyName::seed)
      .def_readwrite("temperature", &PolicyName::temperature);
  m.def("_verify", &Verify, py::arg("mdp"), py::arg("keywords"), py::arg("policy_name"), py::arg("policy"),
        py::arg("weights"));
  m.def("_options", [](const std::string& command) {
    if (command == "verify") return bpql::python::OptionRowsInfo(VerifySettingRows(), VerifySettings{});
    if (command == "learn") {  // the run's table, then the learner's, as in `bpql learn --help`
      py::list rows = bpql::python::OptionRowsInfo(LearnRunRows(), LearnRunSettings{});
      for (const auto& row : bpql::python::OptionRowsInfo(LearnSettingRows(), LearnSettings{})) rows.append(row);
      return rows;
    }
    throw py::value_error(fmt::format("no options table '{}' (verify, learn)", command));
  }, py::arg("command"), "The rows of a command's options table as the Python door sees them (settings.hpp).");
  py::class_<PyVerifyResult>(m, "_VerifyResult")
      .def_property_readonly("_vectors", [](py::object self) {
        const VerifyResult& r = self.cast<const PyVerifyResult&>().result;
        py::dict d;
        d["stationary"] = VectorView(r.stationary.distribution, self);
        d["weights_used"] = VectorView(r.weights, self);
        d["augmented_values"] = VectorView(r.augmented.values, self);
        d["augmented_q"] = RowMatrixView(r.augmented.q, self);
        d["beta_values"] = VectorView(r.beta_values.direct, self);
        d["beta_values_least_squares"] = VectorView(r.beta_values_least_squares, self);
        d["beta_q_projected"] = ColMatrixView(r.beta_q_projected.direct, self);
        d["beta_q_sampled"] = ColMatrixView(r.beta_q_sampled.q, self);
        d["beta_q_sampled_weight"] = ColMatrixView(r.beta_q_sampled.weight, self);
        return d;
      })
      .def_property_readonly("_scalars", [](const PyVerifyResult& self) {
        const VerifyResult& r = self.result;
        py::dict d;
        d["num_states"] = r.space.num_states();
        d["num_actions"] = r.space.num_actions();
        d["delay"] = r.space.delay();
        d["augmented_states"] = r.space.size();
        d["discount"] = r.gamma;
        d["alpha"] = r.alpha;
        d["weights"] = r.weight_source;
        d["irreducible"] = r.stationary.irreducible;
        d["residual_w_norm"] = r.residual_w_norm;
        d["projection_w_error"] = r.projection_w_error;
        d["q_residual_w_norm"] = r.q_residual_w_norm;
        d["engine"] = r.engine;
        d["threads"] = r.threads;
        d["seconds"] = r.seconds_total;
        return d;
      })
      // The auxiliary-delay objects (None without aux_delay): the arrays as views, the
      // numbers as in the document's `aux_delay` object.
      .def_property_readonly("_aux", [](py::object self) -> py::object {
        const PyVerifyResult& r = self.cast<const PyVerifyResult&>();
        if (!r.aux) return py::none();
        const AuxDelayResult& a = *r.aux;
        py::dict d;
        d["aux_delay"] = a.aux_delay;
        d["augmented_states"] = a.aux_space.size();
        d["values"] = VectorView(a.values.direct, self);
        d["values_iterated"] = VectorView(a.values.iterated, self);
        d["q_projected"] = ColMatrixView(a.q_projected.direct, self);
        d["q_sampled"] = ColMatrixView(a.q_sampled.q, self);
        d["q_sampled_weight"] = ColMatrixView(a.q_sampled.weight, self);
        d["residual_w_norm"] = a.residual_w_norm;
        d["projection_w_error"] = a.projection_w_error;
        d["q_residual_w_norm"] = a.q_residual_w_norm;
        d["gram_rank"] = a.gram_rank;
        return d;
      })
      .def("to_dict", [](const PyVerifyResult& self) { return JsonToPython(ResultDocument(self)); })
      .def("write_json", [](const PyVerifyResult& self, const std::string& path) {
        if (!self.aux) {
          ThrowIfError(WriteVerifyResultFile(path, self.mdp, self.result));
          return;
        }
        // As `bpql verify --aux-delay n --json`: the document with its `aux_delay` object.
        StagedOutputs outputs;
        ThrowIfError(StageVerifyResult(&outputs, path, self.mdp, self.result,
                                       nlohmann::json{{"aux_delay", AuxDelayJson(*self.aux)}}));
        ThrowIfError(outputs.Commit());
      }, py::arg("path"))
      .def("report", [](const PyVerifyResult& self) {
        std::string text = VerifyReport(self.mdp, self.result);
        if (self.aux) text += AuxDelayReport(*self.aux, self.result.gamma);
        return text;
      });
}

// The matrix-free operators, the generated policies and the belief matrix.
void BindOperators(py::module_& m) {
  py::class_<PyOperators>(m, "_Operators")
      .def(py::init([](std::shared_ptr<FiniteMdp> mdp, int delay, const py::array_t<double, py::array::c_style | py::array::forcecast>& policy) {
        if (delay < 1) throw py::value_error("delay: the matrix-free operators need delay >= 1");
        AugmentedSpace space = MakeSpace(mdp->num_states, mdp->num_actions, delay);
        if (policy.ndim() != 2 || policy.shape(0) != space.size() || policy.shape(1) != mdp->num_actions)
          throw py::value_error(fmt::format("policy: expected shape (j, m) = ({}, {})", space.size(), mdp->num_actions));
        auto holder = std::make_unique<PyOperators>();
        holder->mdp = std::move(mdp);
        holder->policy = Eigen::Map<const RowMatrix>(policy.data(), space.size(), holder->mdp->num_actions);
        ThrowIfError(ValidatePolicy(holder->policy, space, "policy"));
        holder->ops = std::make_unique<AugmentedOperators>(*holder->mdp, space, holder->policy);
        return holder;
      }), py::arg("mdp"), py::arg("delay"), py::arg("policy"))
      .def_property_readonly("size", [](const PyOperators& o) { return o.ops->space().size(); })
      .def_property_readonly("num_states", [](const PyOperators& o) { return o.mdp->num_states; })
      .def("belief", [](const PyOperators& o, const Eigen::VectorXd& v) {
        if (v.size() != o.mdp->num_states) throw py::value_error("belief: expected a vector of n values");
        Eigen::VectorXd out;
        { py::gil_scoped_release release; o.ops->ApplyBelief(v, &out); }
        return out;
      }, py::arg("v"))
      .def("belief_transpose", [](const PyOperators& o, const Eigen::VectorXd& x) {
        if (x.size() != o.ops->space().size()) throw py::value_error("belief_transpose: expected a vector of j values");
        Eigen::VectorXd out;
        { py::gil_scoped_release release; o.ops->ApplyBeliefTranspose(x, &out); }
        return out;
      }, py::arg("x"))
      .def("chain", [](const PyOperators& o, const Eigen::VectorXd& v) {
        if (v.size() != o.ops->space().size()) throw py::value_error("chain: expected a vector of j values");
        Eigen::VectorXd out;
        { py::gil_scoped_release release; o.ops->ApplyChain(v, &out); }
        return out;
      }, py::arg("v"))
      .def("chain_transpose", [](const PyOperators& o, const Eigen::VectorXd& x) {
        if (x.size() != o.ops->space().size()) throw py::value_error("chain_transpose: expected a vector of j values");
        Eigen::VectorXd out;
        { py::gil_scoped_release release; o.ops->ApplyChainTranspose(x, &out); }
        return out;
      }, py::arg("x"));

  m.def("_uniform_policy", [](const AugmentedSpace& space) { return UniformPolicy(space); }, py::arg("space"));
  m.def("_softmax_policy", [](const AugmentedSpace& space, std::uint64_t seed, double temperature) {
    ThrowIfError(CheckSoftmaxTemperature(temperature));
    return SoftmaxPolicy(space, seed, temperature);
  }, py::arg("space"), py::arg("seed"), py::arg("temperature"));
  m.def("_belief_matrix", [](const FiniteMdp& mdp, int delay) {
    AugmentedSpace space = MakeSpace(mdp.num_states, mdp.num_actions, delay);
    return BeliefMatrix(mdp, space);
  }, py::arg("mdp"), py::arg("delay"));
}

}  // namespace

void BindExact(py::module_& m) {
  BindMdp(m);
  BindVerify(m);
  BindOperators(m);
}

}  // namespace bpql::python
