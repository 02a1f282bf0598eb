// The direx._direx Python module: ESNs and conceptor networks of the learner
// (learner/esn.h, learner/conceptor.h) on NumPy arrays.
//
// Series are NumPy arrays of shape (T, D) (or (T,) for D = 1), time along the
// first axis. A C-contiguous float64 (T, D) array has the memory layout of
// the learner's column-major D x T matrix, so series are read in place and
// outputs are written by the C++ step loops straight into new NumPy arrays:
// no copies. Other layouts and dtypes are converted once. Square matrices
// (conceptors, correlations) go through pybind11's Eigen conversion (copies).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <vector>

#include "learner/cli/experiments.h"
#include "learner/conceptor.h"
#include "learner/esn.h"
#include "learner/metrics.h"
#include "learner/model_io.h"
#include "learner/series_io.h"
#include "learner/signals.h"

namespace py = pybind11;
namespace dl = direx::learner;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using SeriesMap = Eigen::Map<const Eigen::MatrixXd>;

// A (T, D) or (T,) array as a D x T matrix, in place.
SeriesMap AsSeries(const Array& a, const char* what) {
  if (a.ndim() != 1 && a.ndim() != 2)
    throw py::value_error(std::string(what) + ": expected a (T,) or (T, D) array, got " +
                          std::to_string(a.ndim()) + " dimensions");
  const Eigen::Index t = a.shape(0), d = a.ndim() == 2 ? a.shape(1) : 1;
  return SeriesMap(a.data(), d, t);
}

// A new (T, D) float64 array and a D x T view of its memory.
struct Output {
  Array array;
  Eigen::Map<Eigen::MatrixXd> view;
  Output(Eigen::Index dims, Eigen::Index steps)
      : array(std::vector<py::ssize_t>{static_cast<py::ssize_t>(steps),
                                       static_cast<py::ssize_t>(dims)}),
        view(array.mutable_data(), dims, steps) {}
};

// An ESN with its state. build() makes the reservoir once; fit() trains the
// readout on it in place (FitReadout), as often as wanted; generate and run
// continue the state that the last call left.
struct Esn {
  dl::EsnModel model;
  dl::EsnState state;
  bool built = false;
  bool ready = false;

  void RequireBuilt() const {
    if (!built) throw py::value_error("ESN: no reservoir (call build, fit or load)");
  }
  void RequireTrained() const {
    if (!model.is_trained()) throw py::value_error("ESN: not trained (call fit or load)");
  }
  void RequireDims(Eigen::Index rows, int size, const char* what) const {
    if (rows != size)
      throw py::value_error(std::string(what) + ": " + std::to_string(rows) +
                            " dimensions, the ESN's reservoir was built for " +
                            std::to_string(size));
  }

  // A new reservoir (MakeReservoir), its input weights scaled to `scale_to`
  // if given (ScaleInputsToSeries); any old readout and state are dropped.
  void Build(const dl::EsnParams& params, const std::optional<Array>& scale_to) {
    dl::EsnModel m = dl::MakeReservoir(params);
    if (scale_to) {
      const SeriesMap s = AsSeries(*scale_to, "build scale_to");
      RequireDims(s.rows(), params.input_size, "build scale_to");
      dl::ScaleInputsToSeries(m, s);
    }
    model = std::move(m);
    state = dl::MakeState(model);
    built = true;
    ready = false;
  }

  // The readout's own parameters may change between fits; the reservoir's
  // may not (they are baked into W, W_in and b).
  void SetReadout(double ridge, int washout) {
    if (!(ridge >= 0)) throw py::value_error("ridge must be >= 0");
    if (washout < 0) throw py::value_error("washout must be >= 0");
    model.params.ridge = ridge;
    model.params.washout = washout;
  }

  // One-step predictor of `series` on the built reservoir; afterwards
  // generate() continues it.
  void FitPredictor(const Array& series, double ridge, int washout) {
    RequireBuilt();
    const SeriesMap s = AsSeries(series, "fit");
    RequireDims(s.rows(), model.params.input_size, "fit");
    RequireDims(s.rows(), model.params.output_size, "fit (as its own target)");
    SetReadout(ridge, washout);
    py::gil_scoped_release release;
    dl::FitPredictor(model, s, &state);
    state.y = s.col(s.cols() - 1);
    ready = true;
  }

  void Fit(const Array& inputs, const Array& targets, double ridge, int washout) {
    RequireBuilt();
    const SeriesMap u = AsSeries(inputs, "fit X"), y = AsSeries(targets, "fit Y");
    RequireDims(u.rows(), model.params.input_size, "fit X");
    RequireDims(y.rows(), model.params.output_size, "fit Y");
    SetReadout(ridge, washout);
    py::gil_scoped_release release;
    dl::FitReadout(model, u, y, &state);
    ready = true;
  }

  Array Generate(int steps) {
    RequireTrained();
    if (model.params.input_size != model.params.output_size)
      throw py::value_error("generate: the ESN maps inputs to outputs of another size");
    if (!ready) throw py::value_error("generate: no state (call fit, or warmup after load)");
    Output out(model.params.output_size, steps);
    {
      py::gil_scoped_release release;
      dl::Generate(model, state, out.view);
    }
    return out.array;
  }

  Array Run(const Array& inputs) {
    RequireTrained();
    const SeriesMap u = AsSeries(inputs, "run");
    if (u.rows() != model.params.input_size)
      throw py::value_error("run: " + std::to_string(u.rows()) + " input dimensions, the ESN has " +
                            std::to_string(model.params.input_size));
    Output out(model.params.output_size, u.cols());
    {
      py::gil_scoped_release release;
      for (Eigen::Index t = 0; t < u.cols(); ++t) {
        dl::Step(model, state, u.col(t));
        dl::Readout(model, state);
        out.view.col(t) = state.y;
      }
    }
    ready = true;
    return out.array;
  }

  // Drives a fresh state with all but the last sample, then feeds that once:
  // the state fit() leaves when `series` is the training series.
  void Warmup(const Array& series) {
    RequireTrained();
    const SeriesMap s = AsSeries(series, "warmup");
    if (s.rows() != model.params.input_size || s.cols() < 2)
      throw py::value_error("warmup: need >= 2 samples of " +
                            std::to_string(model.params.input_size) + " dimensions");
    state = dl::MakeState(model);
    for (Eigen::Index t = 0; t + 1 < s.cols(); ++t) dl::Step(model, state, s.col(t));
    state.y = s.col(s.cols() - 1);
    ready = true;
  }

  void Save(const std::string& path) const {
    RequireTrained();
    direx::Model proto;
    dl::ToProto(model, proto.mutable_esn());
    proto.set_version(1);
    proto.set_created_by("direx python");
    dl::SaveModel(proto, path);
  }
};

// A conceptor network and, when loaded here, the driven states of its
// patterns (for aperture selection).
struct Conceptors {
  dl::ConceptorNetwork net;
  std::vector<dl::DrivenStates> driven;
  int dims = 1;

  int Count() const { return static_cast<int>(net.primitives.size()); }
  void RequireIndex(int i) const {
    if (i < 0 || i >= Count())
      throw py::index_error("primitive " + std::to_string(i) + " out of range (" +
                            std::to_string(Count()) + ")");
  }

  // Regenerates `steps` outputs with primitive `primitive` or a blend, from
  // x0 (default: 0.1 in every unit, as direx-esn regenerate).
  Array Regenerate(int steps, int primitive, const std::optional<Eigen::VectorXd>& blend,
                   const std::optional<Eigen::VectorXd>& x0) {
    dl::ConceptorState s = dl::MakeConceptorState(net);
    if (blend) {
      dl::SelectBlend(net, s, *blend);
    } else {
      RequireIndex(primitive);
      dl::SelectPrimitive(net, s, primitive);
    }
    if (x0) {
      if (x0->size() != net.size()) throw py::value_error("x0: expected reservoir_size values");
      s.x = *x0;
    } else {
      s.x.setConstant(0.1);
    }
    Output out(net.W_out.rows(), steps);
    {
      py::gil_scoped_release release;
      dl::Regenerate(net, s, out.view);
    }
    return out.array;
  }

  void Save(const std::string& path) const {
    direx::Model proto;
    dl::ToProto(net, &proto);
    proto.set_version(1);
    proto.set_created_by("direx python");
    dl::SaveModel(proto, path);
  }
};

std::vector<Eigen::MatrixXd> PatternList(const std::vector<Array>& patterns) {
  std::vector<Eigen::MatrixXd> out;
  for (const auto& p : patterns) out.emplace_back(AsSeries(p, "patterns"));
  if (out.empty()) throw py::value_error("patterns: at least one");
  return out;
}

std::vector<std::string> Names(const std::optional<std::vector<std::string>>& names, size_t n) {
  if (names) {
    if (names->size() != n) throw py::value_error("names: one per pattern");
    return *names;
  }
  std::vector<std::string> out;
  for (size_t i = 0; i < n; ++i) out.push_back("p" + std::to_string(i));
  return out;
}

Conceptors Load(dl::EsnParams params, const std::vector<Array>& patterns,
                const std::vector<double>& apertures,
                const std::optional<std::vector<std::string>>& names, const dl::LoadingParams& lp) {
  Conceptors c;
  const auto list = PatternList(patterns);
  params.input_size = static_cast<int>(list[0].rows());
  std::vector<double> a = apertures;
  if (a.size() == 1) a.assign(list.size(), a[0]);
  if (a.size() != list.size()) throw py::value_error("apertures: one, or one per pattern");
  c.dims = params.input_size;
  c.net = dl::LoadPatterns(dl::MakeReservoir(params), list, Names(names, list.size()), a, lp,
                           &c.driven);
  return c;
}

py::object LoadFile(const std::string& path) {
  const direx::Model proto = dl::LoadModelFile(path);
  if (proto.primitives_size() > 0) {
    Conceptors c;
    c.net = dl::NetworkFromProto(proto);
    c.dims = static_cast<int>(c.net.W_out.rows());
    return py::cast(std::move(c));
  }
  Esn e;
  e.model = dl::EsnFromProto(proto.esn());
  e.state = dl::MakeState(e.model);
  e.built = true;
  return py::cast(std::move(e));
}

}  // namespace

PYBIND11_MODULE(_direx, m) {
  m.doc() = "direx learner: echo-state networks and conceptors (C++ core).";
  py::register_exception<dl::SeriesFileError>(m, "SeriesFileError", PyExc_ValueError);

  py::enum_<dl::Distribution>(m, "Distribution")
      .value("uniform", dl::Distribution::kUniform)
      .value("normal", dl::Distribution::kNormal);

  py::class_<dl::EsnParams>(m, "EsnParams", "ESN hyper-parameters (learner/esn.h EsnParams)")
      .def(py::init<>())
      .def_readwrite("reservoir_size", &dl::EsnParams::reservoir_size)
      .def_readwrite("input_size", &dl::EsnParams::input_size)
      .def_readwrite("output_size", &dl::EsnParams::output_size)
      .def_readwrite("spectral_radius", &dl::EsnParams::spectral_radius)
      .def_readwrite("leak_rate", &dl::EsnParams::leak_rate)
      .def_readwrite("input_scaling", &dl::EsnParams::input_scaling)
      .def_readwrite("bias_scaling", &dl::EsnParams::bias_scaling)
      .def_readwrite("density", &dl::EsnParams::density)
      .def_readwrite("ridge", &dl::EsnParams::ridge)
      .def_readwrite("washout", &dl::EsnParams::washout)
      .def_readwrite("seed", &dl::EsnParams::seed)
      .def_readwrite("readout_uses_input", &dl::EsnParams::readout_uses_input)
      .def_readwrite("readout_uses_bias", &dl::EsnParams::readout_uses_bias)
      .def_readwrite("reservoir_distribution", &dl::EsnParams::reservoir_distribution)
      .def_readwrite("input_distribution", &dl::EsnParams::input_distribution)
      .def_readwrite("bias_distribution", &dl::EsnParams::bias_distribution);

  m.def("user_params", &dl::UserEsnParams, py::arg("closed_loop") = true,
        "the EsnParams direx.ESN and direx-esn esn --input start from (learner/esn.h); "
        "closed_loop=False: those of an input-to-target mapping (readout on [1; u; x])");

  py::class_<dl::LoadingParams>(m, "LoadingParams", "conceptor loading (learner/conceptor.h)")
      .def(py::init<>())
      .def_readwrite("washout", &dl::LoadingParams::washout)
      .def_readwrite("ridge_W", &dl::LoadingParams::ridge_W)
      .def_readwrite("ridge_out", &dl::LoadingParams::ridge_out);

  m.def(
      "conceptor_defaults",
      [] {
        const auto c = dl::cli::DefaultConceptorProtocol(true);
        return py::make_tuple(c.reservoir, c.loading);
      },
      "the reservoir and loading parameters of direx-esn conceptor");

  py::class_<Esn>(m, "EsnCore", "an ESN and its state (use direx.ESN)")
      .def(py::init<>())
      .def("build", &Esn::Build, py::arg("params"), py::arg("scale_to") = py::none(),
           "a new reservoir for params (input_size, output_size set); scale_to: a (T, K) "
           "series to scale the input weights to")
      .def("fit_predictor", &Esn::FitPredictor, py::arg("series"), py::arg("ridge"),
           py::arg("washout"))
      .def("fit", &Esn::Fit, py::arg("inputs"), py::arg("targets"), py::arg("ridge"),
           py::arg("washout"))
      .def_property_readonly("built", [](const Esn& e) { return e.built; })
      .def("generate", &Esn::Generate, py::arg("steps"))
      .def("run", &Esn::Run, py::arg("inputs"))
      .def("warmup", &Esn::Warmup, py::arg("series"))
      .def("save", &Esn::Save, py::arg("path"))
      .def_property_readonly("params", [](const Esn& e) { return e.model.params; })
      .def_property_readonly("trained", [](const Esn& e) { return e.model.is_trained(); })
      .def_property_readonly("kernel", [](const Esn& e) { return dl::RecurrentKernel(e.model); })
      .def_property_readonly("W_in", [](const Esn& e) { return e.model.W_in; })
      .def_property_readonly("W_out", [](const Esn& e) { return e.model.W_out; })
      .def_property_readonly("bias", [](const Esn& e) { return e.model.b; })
      .def_property(
          "x", [](const Esn& e) { return e.state.x; },
          [](Esn& e, const Eigen::VectorXd& x) {
            if (x.size() != e.state.x.size()) throw py::value_error("x: wrong size");
            e.state.x = x;
          });

  py::class_<Conceptors>(m, "ConceptorNetwork",
                         "a reservoir with loaded patterns, one conceptor each")
      .def_static("load", &Load, py::arg("params"), py::arg("patterns"),
                  py::arg("apertures") = std::vector<double>{10.0}, py::arg("names") = py::none(),
                  py::arg("loading") = dl::LoadingParams{},
                  "batch loading (spec 2.3) of (T, D) patterns into a new reservoir")
      .def("__len__", &Conceptors::Count)
      .def_property_readonly("names",
                             [](const Conceptors& c) {
                               std::vector<std::string> n;
                               for (const auto& p : c.net.primitives) n.push_back(p.name);
                               return n;
                             })
      .def_property_readonly("apertures",
                             [](const Conceptors& c) {
                               std::vector<double> a;
                               for (const auto& p : c.net.primitives) a.push_back(p.aperture);
                               return a;
                             })
      .def_property_readonly("size", [](const Conceptors& c) { return c.net.size(); })
      .def("conceptor",
           [](const Conceptors& c, int i) {
             c.RequireIndex(i);
             return c.net.primitives[static_cast<size_t>(i)].C;
           })
      .def("correlation",
           [](const Conceptors& c, int i) {
             c.RequireIndex(i);
             return c.net.primitives[static_cast<size_t>(i)].R;
           })
      .def("set_aperture",
           [](Conceptors& c, int i, double a) {
             c.RequireIndex(i);
             dl::SetAperture(c.net, i, a);
           })
      .def(
          "select_aperture",
          [](Conceptors& c, int i, const std::string& criterion, double min_a, double max_a,
             int horizon) {
            c.RequireIndex(i);
            const auto grid = dl::ApertureGrid(min_a, max_a, 4);
            if (criterion == "norm") {
              dl::SetAperture(c.net, i,
                              dl::SelectApertureByNormGradient(
                                  c.net.primitives[static_cast<size_t>(i)].R, grid));
            } else if (criterion == "validation") {
              if (c.driven.size() != c.net.primitives.size())
                throw py::value_error(
                    "select_aperture: validation needs the driven states of "
                    "a network loaded in this process");
              dl::SelectApertureByValidation(c.net, i, c.driven[static_cast<size_t>(i)], grid,
                                             horizon, 5);
            } else {
              throw py::value_error("criterion: validation or norm");
            }
            return c.net.primitives[static_cast<size_t>(i)].aperture;
          },
          py::arg("index"), py::arg("criterion") = "validation", py::arg("min_aperture") = 1.0,
          py::arg("max_aperture") = 1e5, py::arg("horizon") = 84)
      .def("last_state",
           [](const Conceptors& c, int i) -> Eigen::VectorXd {
             c.RequireIndex(i);
             if (c.driven.size() != c.net.primitives.size())
               throw py::value_error("last_state: only for networks loaded in this process");
             const auto& X = c.driven[static_cast<size_t>(i)].X;
             return X.col(X.cols() - 1);
           })
      .def("regenerate", &Conceptors::Regenerate, py::arg("steps"), py::arg("primitive") = 0,
           py::arg("blend") = py::none(), py::arg("x0") = py::none(),
           "closed-loop regeneration (spec 2.4) of a primitive or a convex blend (morphing, "
           "spec 2.7); returns (steps, D)")
      .def("save", &Conceptors::Save, py::arg("path"));

  m.def("load", &LoadFile, py::arg("path"),
        "a model file of direx-esn or save(): an EsnCore or a ConceptorNetwork");

  // Conceptor matrices (spec 2.2, 2.5-2.7).
  m.def(
      "correlation",
      [](const Eigen::MatrixXd& states) { return dl::Correlation(states.transpose()); },
      py::arg("states"), "R = X^T X / T of states (T, N)");
  m.def("conceptor", &dl::ConceptorFromCorrelation, py::arg("R"), py::arg("aperture"),
        "C = R (R + aperture^-2 I)^-1");
  m.def("adapt_aperture", &dl::AdaptAperture, py::arg("C"), py::arg("gamma"));
  m.def("not_", &dl::Not, py::arg("C"));
  m.def("and_", &dl::And, py::arg("C"), py::arg("B"), py::arg("tolerance") = 1e-10);
  m.def("or_", &dl::Or, py::arg("C"), py::arg("B"), py::arg("tolerance") = 1e-10);
  m.def("morph", &dl::Morph, py::arg("conceptors"), py::arg("weights"));

  m.def(
      "nrmse",
      [](const Array& target, const Array& output) {
        return dl::Nrmse(AsSeries(target, "target"), AsSeries(output, "output"));
      },
      py::arg("target"), py::arg("output"),
      "standard NRMSE (RMSE / std of the target, per dimension, averaged)");
  m.def(
      "mackey_glass",
      [](int length, std::uint64_t seed) {
        if (length < 1) throw py::value_error("mackey_glass: length must be >= 1");
        const Eigen::RowVectorXd s = dl::MackeyGlass(length, seed);
        Output out(1, length);
        out.view = s;
        return out.array;
      },
      py::arg("length"), py::arg("seed") = 1,
      "direx's Mackey-Glass series (tau 17, learner/signals.h) as a (length, 1) array");
  m.def(
      "read_series",
      [](const std::string& path) {
        const dl::Series s = dl::ReadSeries(path);
        Output out(s.values.rows(), s.values.cols());
        out.view = s.values;
        return py::make_tuple(out.array, s.names);
      },
      py::arg("path"), "a CSV or .npy series as ((T, D) array, header names)");
}
