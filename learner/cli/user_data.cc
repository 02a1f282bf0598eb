#include "learner/cli/user_data.h"

#include <cstdio>
#include <ostream>
#include <stdexcept>

#include "learner/metrics.h"
#include "learner/model_io.h"
#include "learner/series_io.h"

namespace direx::learner::cli {

namespace {

// 17 significant digits: the printed numbers identify the doubles exactly.
std::string Exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

[[noreturn]] void Fail(const std::string& message) { throw std::invalid_argument(message); }

// The first `washout + train` samples train, the next `test` test. Negative
// train or test are defaults: test a fifth of the series, train the rest.
void Split(const std::string& path, Eigen::Index length, int washout, int* train, int* test) {
  if (*test < 0) *test = static_cast<int>(length / 5);
  if (*train < 0) *train = static_cast<int>(length) - washout - *test;
  if (*test < 1 || *train < 2 || washout + *train + *test > length)
    Fail(path + ": " + std::to_string(length) + " samples, too few for washout " +
         std::to_string(washout) + " + train " + std::to_string(*train) + " + test " +
         std::to_string(*test) + " (train >= 2, test >= 1)");
}

void SaveEsn(const EsnModel& model, const std::string& path, const std::string& by) {
  direx::Model proto;
  ToProto(model, proto.mutable_esn());
  proto.set_version(1);
  proto.set_created_by(by);
  SaveModel(proto, path);
}

}  // namespace

int EsnOnFiles(EsnParams p, const EsnFileOptions& o, std::ostream& out) {
  const Series input = ReadSeries(o.input);
  const Eigen::Index length = input.values.cols();
  int train = o.train, test = o.test;
  Split(o.input, length, p.washout, &train, &test);
  const int t_end = p.washout + train;
  p.input_size = static_cast<int>(input.values.rows());
  Eigen::MatrixXd outputs, truth;
  EsnModel model;
  if (o.target.empty()) {
    // One-step predictor, then closed-loop generation from the post-training
    // state: the true last training sample is fed once (as RunEsn does).
    p.output_size = p.input_size;
    EsnState state;
    model = MakeReservoir(p);
    if (o.scale_inputs) ScaleInputsToSeries(model, input.values.leftCols(t_end));
    FitPredictor(model, input.values.leftCols(t_end), &state);
    state.y = input.values.col(t_end - 1);
    outputs.resize(p.output_size, test);
    Generate(model, state, outputs);
    truth = input.values.middleCols(t_end, test);
  } else {
    const Series target = ReadSeries(o.target);
    if (target.values.cols() != length)
      throw SeriesFileError(o.target, 0, 0,
                            o.target + ": " + std::to_string(target.values.cols()) +
                                " rows, but the input " + o.input + " has " +
                                std::to_string(length));
    p.output_size = static_cast<int>(target.values.rows());
    EsnState state;
    model = MakeReservoir(p);
    if (o.scale_inputs) ScaleInputsToSeries(model, input.values.leftCols(t_end));
    FitReadout(model, input.values.leftCols(t_end), target.values.leftCols(t_end), &state);
    // Teacher forced on the test inputs, continuing from the training state.
    outputs.resize(p.output_size, test);
    for (int t = 0; t < test; ++t) {
      Step(model, state, input.values.col(t_end + t));
      Readout(model, state);
      outputs.col(t) = state.y;
    }
    truth = target.values.middleCols(t_end, test);
  }
  out << "esn " << o.input << (o.target.empty() ? " (generative)" : " -> " + o.target) << ": dims "
      << p.input_size << " -> " << p.output_size << ", N=" << p.reservoir_size
      << " leak=" << p.leak_rate << " rho=" << p.spectral_radius << " ridge=" << p.ridge
      << " seed=" << p.seed << (o.scale_inputs ? ", inputs scaled to the series" : "")
      << ", washout " << p.washout << " + train " << train << ", test " << test << "\n";
  out << "nrmse " << Exact(Nrmse(truth, outputs)) << "\n";
  if (!o.output.empty()) {
    WriteSeries(o.output, outputs);
    out << "wrote " << test << " steps to " << o.output << "\n";
  }
  if (!o.save.empty()) {
    SaveEsn(model, o.save, "direx-esn esn");
    out << "saved the ESN to " << o.save << "\n";
  }
  return 0;
}

FilePatterns ReadPatternFiles(const std::vector<std::string>& files, int dims_per_pattern) {
  FilePatterns fp;
  int dims = -1;
  std::string first;
  for (const std::string& path : files) {
    const Series s = ReadSeries(path);
    const int cols = static_cast<int>(s.values.rows());
    const int k = dims_per_pattern > 0 ? dims_per_pattern : cols;
    if (cols % k != 0)
      throw SeriesFileError(path, 0, 0,
                            path + ": " + std::to_string(cols) +
                                " columns, not a multiple of --dims-per-pattern " +
                                std::to_string(k));
    if (dims < 0) {
      dims = k;
      first = path;
    } else if (k != dims) {
      throw SeriesFileError(path, 0, 0,
                            path + ": patterns of " + std::to_string(k) + " dimensions, but " +
                                first + " has " + std::to_string(dims) +
                                " (one reservoir needs one input size)");
    }
    for (int c = 0; c < cols; c += k) {
      fp.patterns.emplace_back(s.values.middleRows(c, k));
      std::string name;
      for (int i = c; i < c + k; ++i) {
        const std::string n = static_cast<size_t>(i) < s.names.size()
                                  ? s.names[static_cast<size_t>(i)]
                                  : path + ":" + std::to_string(i + 1);
        name += (i > c ? "+" : "") + n;
      }
      fp.names.push_back(name);
    }
  }
  if (fp.patterns.empty()) Fail("conceptor: no --patterns-file given");
  return fp;
}

int ConceptorsOnFiles(ConceptorProtocol protocol, const ConceptorFileOptions& o, std::uint64_t seed,
                      std::ostream& out) {
  const FilePatterns fp = ReadPatternFiles(o.files, o.dims_per_pattern);
  // One training length for all: the shortest pattern's, if not given.
  Eigen::Index shortest = fp.patterns[0].cols();
  for (const auto& m : fp.patterns) shortest = std::min(shortest, m.cols());
  protocol.train = o.train >= 0
                       ? o.train
                       : static_cast<int>(shortest) - protocol.loading.washout - protocol.horizon;
  if (protocol.train < 1)
    Fail(o.files[0] + ": patterns of " + std::to_string(shortest) +
         " samples are too short for washout " + std::to_string(protocol.loading.washout) +
         " + horizon " + std::to_string(protocol.horizon));
  ConceptorNetwork net;
  std::vector<Eigen::MatrixXd> continuations;
  const ConceptorResult r =
      RunConceptorsOn(protocol, fp.patterns, fp.names, seed, &net, &continuations);
  out << "conceptors: " << fp.patterns.size() << " patterns of " << fp.patterns[0].rows()
      << " dimensions, N=" << protocol.reservoir.reservoir_size << " seed=" << seed << ", washout "
      << protocol.loading.washout << " + train " << protocol.train << ", horizon "
      << protocol.horizon << ", criterion " << protocol.criterion << "\n";
  for (size_t j = 0; j < fp.names.size(); ++j)
    out << fp.names[j] << ": nrmse " << Exact(r.nrmse[j]) << " aperture " << Exact(r.apertures[j])
        << "\n";
  if (!o.output.empty()) {
    const Eigen::Index d = fp.patterns[0].rows();
    Eigen::MatrixXd all(d * static_cast<Eigen::Index>(continuations.size()), protocol.horizon);
    std::vector<std::string> names;
    for (size_t j = 0; j < continuations.size(); ++j) {
      all.middleRows(static_cast<Eigen::Index>(j) * d, d) = continuations[j];
      for (Eigen::Index i = 0; i < d; ++i)
        names.push_back(d == 1 ? fp.names[j] : fp.names[j] + "[" + std::to_string(i) + "]");
    }
    WriteSeries(o.output, all, names);
    out << "wrote the continuations to " << o.output << "\n";
  }
  if (!o.save.empty()) {
    direx::Model model;
    ToProto(net, &model);
    model.set_version(1);
    model.set_created_by("direx-esn conceptor --patterns-file");
    SaveModel(model, o.save);
    out << "saved " << net.primitives.size() << " primitives to " << o.save << "\n";
  }
  return 0;
}

int RegenerateFromModel(const RegenerateOptions& o, std::ostream& out) {
  const direx::Model proto = LoadModelFile(o.model);
  // A model of the wrong shape is the user's file: name it.
  auto named = [&](auto from_proto) {
    try {
      return from_proto();
    } catch (const std::invalid_argument& e) {
      Fail(o.model + ": " + e.what());
    }
  };
  if (proto.primitives_size() > 0) {
    const ConceptorNetwork net = named([&] { return NetworkFromProto(proto); });
    ConceptorState state = MakeConceptorState(net);
    if (!o.blend.empty()) {
      SelectBlend(net, state,
                  Eigen::Map<const Eigen::VectorXd>(o.blend.data(),
                                                    static_cast<Eigen::Index>(o.blend.size())));
    } else {
      if (o.primitive < 0 || o.primitive >= static_cast<int>(net.primitives.size()))
        Fail(o.model + ": --primitive " + std::to_string(o.primitive) + " out of range (" +
             std::to_string(net.primitives.size()) + " primitives)");
      SelectPrimitive(net, state, o.primitive);
    }
    state.x.setConstant(0.1);
    Eigen::MatrixXd y(net.W_out.rows(), o.steps);
    Regenerate(net, state, y);
    if (!o.output.empty()) {
      WriteSeries(o.output, y);
      out << "wrote " << o.steps << " steps to " << o.output << "\n";
      return 0;
    }
    out << "step";
    for (Eigen::Index d = 0; d < y.rows(); ++d)
      out << (y.rows() == 1 ? ",y" : ",y" + std::to_string(d));
    out << "\n";
    for (int t = 0; t < o.steps; ++t) {
      out << t;
      for (Eigen::Index d = 0; d < y.rows(); ++d) out << "," << y(d, t);
      out << "\n";
    }
    return 0;
  }
  // A plain ESN.
  if (!proto.has_esn()) Fail(o.model + ": no ESN in the model file");
  const EsnModel model = named([&] { return EsnFromProto(proto.esn()); });
  if (!model.is_trained()) Fail(o.model + ": the ESN has no trained readout (esn.w_out)");
  const int k = model.params.input_size, l = model.params.output_size;
  EsnState state = MakeState(model);
  Eigen::MatrixXd y;
  std::string what;
  if (!o.input.empty()) {
    // Driven run: one output per input sample.
    const Series in = ReadSeries(o.input);
    RequireDimensions(in, k, o.input, "the model's input (" + o.model + ")");
    y.resize(l, in.values.cols());
    for (Eigen::Index t = 0; t < in.values.cols(); ++t) {
      Step(model, state, in.values.col(t));
      Readout(model, state);
      y.col(t) = state.y;
    }
    what = "ran " + std::to_string(y.cols()) + " steps on " + o.input;
    if (!o.target.empty()) {
      const Series target = ReadSeries(o.target);
      RequireDimensions(target, l, o.target, "the model's output (" + o.model + ")");
      if (target.values.cols() != y.cols())
        throw SeriesFileError(o.target, 0, 0,
                              o.target + ": " + std::to_string(target.values.cols()) +
                                  " rows, but the input has " + std::to_string(y.cols()));
      out << "nrmse " << Exact(Nrmse(target.values, y)) << "\n";
    }
  } else {
    if (o.warmup.empty())
      Fail(
          "regenerate: a plain ESN needs --warmup FILE (a series to drive it into its state "
          "before generating) or --input FILE");
    if (k != l)
      Fail(o.model + ": the ESN maps " + std::to_string(k) + " inputs to " + std::to_string(l) +
           " outputs, so it cannot run in closed loop; use --input");
    // Drive with all but the last warm-up sample, feed that once, then loop:
    // the state EsnOnFiles generates from, when the warm-up is its training part.
    const Series w = ReadSeries(o.warmup);
    RequireDimensions(w, k, o.warmup, "the model's input (" + o.model + ")");
    if (w.values.cols() < 2) Fail(o.warmup + ": need at least 2 warm-up samples");
    for (Eigen::Index t = 0; t + 1 < w.values.cols(); ++t) Step(model, state, w.values.col(t));
    state.y = w.values.col(w.values.cols() - 1);
    y.resize(l, o.steps);
    Generate(model, state, y);
    what = "generated " + std::to_string(o.steps) + " steps after " + o.warmup;
  }
  if (!o.output.empty()) {
    WriteSeries(o.output, y);
    out << what << " to " << o.output << "\n";
  } else {
    for (Eigen::Index t = 0; t < y.cols(); ++t)
      for (Eigen::Index d = 0; d < y.rows(); ++d)
        out << Exact(y(d, t)) << (d + 1 < y.rows() ? "," : "\n");
  }
  return 0;
}

}  // namespace direx::learner::cli
