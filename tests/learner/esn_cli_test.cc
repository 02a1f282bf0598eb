// Runs the real direx-esn binary on users' files: the numbers it prints and
// writes equal those of the same protocol through the C++ API, and bad
// files end with exit code 2 and a message naming file, line and column.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "learner/cli/experiments.h"
#include "learner/conceptor.h"
#include "learner/metrics.h"
#include "learner/model_io.h"
#include "learner/series_io.h"
#include "learner/signals.h"

namespace direx::learner {
namespace {

struct CliRun {
  int status = -1;
  std::string out, err;
};

// Per process: ctest runs each test of this file as its own process, two at a time,
// and they shared the captured stdout/stderr files (a flaky failure under -j2).
std::string Temp(const std::string& name) {
  return ::testing::TempDir() + "/esn_cli_" + std::to_string(getpid()) + "_" + name;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CliRun DirexEsn(const std::string& args) {
  const char* bin = std::getenv("DIREX_BIN_DIR");
  const std::string dir = bin ? bin : DIREX_BUILD_DIR "/bin";
  const std::string out = Temp("stdout.txt"), err = Temp("stderr.txt");
  const std::string cmd = dir + "/direx-esn " + args + " >" + out + " 2>" + err;
  CliRun r;
  const int raw = std::system(cmd.c_str());
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

// The value printed after `key` on the line that starts with `line_start`.
double Printed(const std::string& out, const std::string& line_start, const std::string& key) {
  std::istringstream ss(out);
  std::string line;
  while (std::getline(ss, line)) {
    if (line.rfind(line_start, 0) != 0) continue;
    const size_t k = line.find(key);
    if (k != std::string::npos) return std::strtod(line.c_str() + k + key.size(), nullptr);
  }
  ADD_FAILURE() << "no '" << line_start << "..." << key << "' in:\n" << out;
  return NAN;
}

// Three sines of periods no demo uses (the demos: 7.3, 104.7, 8.83, 9.83, 5,
// 6, 10, 11, 12, 15), one column each.
Eigen::MatrixXd ThreeSines(int length) {
  Eigen::MatrixXd m(3, length);
  m.row(0) = Sine(length, 6.3);
  m.row(1) = Sine(length, 13.7, 0.4);
  m.row(2) = 0.8 * Sine(length, 21.1, 1.0);
  return m;
}

// A two-dimensional series: a Lissajous-like figure.
Eigen::MatrixXd TwoDimensional(int length) {
  Eigen::MatrixXd m(2, length);
  m.row(0) = Sine(length, 11.3);
  m.row(1) = (Sine(length, 11.3, M_PI / 2).array() * Sine(length, 37.0).array()).matrix();
  return m;
}

// The conceptor protocol of direx-esn, through the library API: one reservoir,
// batch loading, aperture by closed-loop validation on a log grid, and the
// continuation from the last driven state scored against the true one.
struct ApiResult {
  std::vector<double> nrmse, aperture;
  std::vector<Eigen::MatrixXd> continuation;
};
ApiResult ConceptorsThroughApi(const std::vector<Eigen::MatrixXd>& patterns, std::uint64_t seed,
                               int horizon) {
  const cli::ConceptorProtocol proto = cli::DefaultConceptorProtocol(true);
  EsnParams p = proto.reservoir;
  p.seed = seed;
  p.input_size = static_cast<int>(patterns[0].rows());
  const int t_end = static_cast<int>(patterns[0].cols()) - horizon;
  std::vector<Eigen::MatrixXd> train;
  std::vector<std::string> names;
  for (const auto& m : patterns) {
    train.emplace_back(m.leftCols(t_end));
    names.push_back("p" + std::to_string(names.size()));
  }
  std::vector<DrivenStates> driven;
  ConceptorNetwork net =
      LoadPatterns(MakeReservoir(p), train, names, std::vector<double>(patterns.size(), 10.0),
                   proto.loading, &driven);
  ApiResult r;
  const auto grid = ApertureGrid(proto.min_aperture, proto.max_aperture, 4);
  for (size_t j = 0; j < patterns.size(); ++j) {
    const int jj = static_cast<int>(j);
    SelectApertureByValidation(net, jj, driven[j], grid, proto.validation_horizon, 5);
    ConceptorState s = MakeConceptorState(net);
    SelectPrimitive(net, s, jj);
    s.x = driven[j].X.col(driven[j].X.cols() - 1);
    Eigen::MatrixXd out(p.input_size, horizon);
    Regenerate(net, s, out);
    r.nrmse.push_back(Nrmse(patterns[j].middleCols(t_end, horizon), out));
    r.aperture.push_back(net.primitives[j].aperture);
    r.continuation.push_back(out);
  }
  return r;
}

TEST(EsnCli, ConceptorsFromCsvAndNpyEqualTheCppApi) {
  const int length = 1400, horizon = 84;
  const Eigen::MatrixXd sines = ThreeSines(length);
  WriteCsv(Temp("sines.csv"), sines, {"p6.3", "p13.7", "p21.1"});
  const CliRun run = DirexEsn("--first-seed 3 conceptor --patterns-file " + Temp("sines.csv") +
                              " --dims-per-pattern 1 --output " + Temp("sines_out.npy"));
  ASSERT_EQ(run.status, 0) << run.err;
  const ApiResult api =
      ConceptorsThroughApi({sines.row(0), sines.row(1), sines.row(2)}, 3, horizon);
  const char* names[] = {"p6.3", "p13.7", "p21.1"};
  const Eigen::MatrixXd written = ReadSeries(Temp("sines_out.npy")).values;
  ASSERT_EQ(written.rows(), 3);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(Printed(run.out, names[j], "nrmse "), api.nrmse[j]) << names[j];
    EXPECT_EQ(Printed(run.out, names[j], "aperture "), api.aperture[j]) << names[j];
    EXPECT_EQ(Eigen::MatrixXd(written.row(j)), api.continuation[static_cast<size_t>(j)]);
    // And the numbers are those of a working network, not of two equal failures.
    EXPECT_LT(api.nrmse[static_cast<size_t>(j)], 0.05) << names[j];
  }

  const Eigen::MatrixXd two = TwoDimensional(length);
  WriteNpy(Temp("two.npy"), two);
  const CliRun run2 = DirexEsn("--first-seed 3 conceptor --patterns-file " + Temp("two.npy") +
                               " --output " + Temp("two_out.csv"));
  ASSERT_EQ(run2.status, 0) << run2.err;
  const ApiResult api2 = ConceptorsThroughApi({two}, 3, horizon);
  EXPECT_EQ(Printed(run2.out, Temp("two.npy") + ":1+", "nrmse "), api2.nrmse[0]);
  EXPECT_EQ(ReadSeries(Temp("two_out.csv")).values, api2.continuation[0]);
  EXPECT_LT(api2.nrmse[0], 0.05);
}

TEST(EsnCli, SavedEsnRegeneratesTheSameSteps) {
  const Eigen::MatrixXd two = TwoDimensional(1200);
  WriteCsv(Temp("esn.csv"), two);
  const CliRun run =
      DirexEsn("esn --input " + Temp("esn.csv") +
               " --train 800 --test 300 --leak 1 --rho 0.8 --input-scaling 0.2 --bias-scaling 0.2 "
               "--ridge 1e-10 --readout-input 1 --output " +
               Temp("esn_out.npy") + " --save " + Temp("esn.pb"));
  ASSERT_EQ(run.status, 0) << run.err;
  // The same through the API: train on washout (100) + 800, generate 300.
  EsnParams p;
  p.seed = 1;
  p.leak_rate = 1;
  p.spectral_radius = 0.8;
  p.input_scaling = 0.2;
  p.bias_scaling = 0.2;
  p.ridge = 1e-10;
  p.readout_uses_input = true;
  p.input_size = p.output_size = 2;
  EsnState state;
  const EsnModel model = TrainPredictor(MakeReservoir(p), two.leftCols(900), &state);
  state.y = two.col(899);
  Eigen::MatrixXd y(2, 300);
  Generate(model, state, y);
  EXPECT_EQ(ReadSeries(Temp("esn_out.npy")).values, y);
  EXPECT_EQ(Printed(run.out, "nrmse", " "), Nrmse(two.middleCols(900, 300), y));
  EXPECT_LT(Nrmse(two.middleCols(900, 300), y), 0.01);
  // The saved model, warmed up on the training part, continues identically.
  WriteCsv(Temp("warm.csv"), two.leftCols(900));
  const CliRun regen = DirexEsn("regenerate --model " + Temp("esn.pb") + " --warmup " +
                                Temp("warm.csv") + " --steps 300 --output " + Temp("regen.npy"));
  ASSERT_EQ(regen.status, 0) << regen.err;
  EXPECT_EQ(ReadSeries(Temp("regen.npy")).values, y);
}

TEST(EsnCli, InputToTargetMappingIsMultiDimensional) {
  // Target: a delayed, mixed copy of a 2-D input; output 1-D.
  const Eigen::MatrixXd u = TwoDimensional(900);
  Eigen::MatrixXd y(1, 900);
  y(0, 0) = 0;
  for (int t = 1; t < 900; ++t) y(0, t) = 0.5 * u(0, t - 1) - 0.3 * u(1, t);
  WriteNpy(Temp("u.npy"), u);
  WriteCsv(Temp("y.csv"), y);
  const CliRun run = DirexEsn("esn --input " + Temp("u.npy") + " --target " + Temp("y.csv") +
                              " --test 200 --save " + Temp("map.pb"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("dims 2 -> 1"), std::string::npos) << run.out;
  EXPECT_LT(Printed(run.out, "nrmse", " "), 0.05);
  // The saved mapping runs on input alone and is scored against a target file.
  const CliRun again = DirexEsn("regenerate --model " + Temp("map.pb") + " --input " +
                                Temp("u.npy") + " --target " + Temp("y.csv"));
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_LT(Printed(again.out, "nrmse", " "), 0.05);
}

// Exit code 2 and a message that names the file and the position.
void ExpectBadFile(const std::string& args, const std::vector<std::string>& words) {
  const CliRun r = DirexEsn(args);
  EXPECT_EQ(r.status, 2) << args << "\n" << r.out << r.err;
  for (const auto& w : words)
    EXPECT_NE(r.err.find(w), std::string::npos) << "'" << w << "' in " << r.err;
}

std::string Text(const std::string& name, const std::string& text) {
  std::ofstream(Temp(name), std::ios::trunc) << text;
  return Temp(name);
}

TEST(EsnCli, BadFilesNameFileLineAndColumn) {
  std::string csv = "a,b\n";
  for (int t = 0; t < 300; ++t)
    csv += std::to_string(std::sin(t * 0.3)) + "," + std::to_string(t % 7) + "\n";
  const std::string ragged = Text("ragged.csv", csv + "0.5\n");
  ExpectBadFile("esn --input " + ragged, {ragged + ", line 302, column 2: ragged row"});
  const std::string nan = Text("nan.csv", "x\n0.1\n0.2\nnan\n0.4\n");
  ExpectBadFile("conceptor --patterns-file " + nan, {nan + ", line 4, column 1: NaN"});
  const std::string empty = Text("empty.csv", "");
  ExpectBadFile("esn --input " + empty, {empty + ": empty file"});
  Eigen::MatrixXd bad = ThreeSines(50);
  bad(2, 17) = NAN;
  WriteNpy(Temp("nan.npy"), bad);
  ExpectBadFile("esn --input " + Temp("nan.npy"), {Temp("nan.npy") + ", row 18, column 3: NaN"});
  // Wrong dimensions: patterns of 1 and 2 dimensions in one reservoir.
  WriteCsv(Temp("one.csv"), ThreeSines(700).topRows(1));
  WriteCsv(Temp("two.csv"), ThreeSines(700).topRows(2));
  ExpectBadFile(
      "conceptor --patterns-file " + Temp("one.csv") + " --patterns-file " + Temp("two.csv"),
      {Temp("two.csv") + ": patterns of 2 dimensions, but " + Temp("one.csv") + " has 1"});
}

TEST(EsnCli, ModelsOfTheWrongShapeAreNamed) {
  WriteCsv(Temp("series1.csv"), ThreeSines(400).topRows(1));
  ASSERT_EQ(DirexEsn("esn --input " + Temp("series1.csv") + " --save " + Temp("m1.pb")).status, 0);
  // A 1-D model warmed up with a 3-D series.
  WriteCsv(Temp("series3.csv"), ThreeSines(400));
  ExpectBadFile("regenerate --model " + Temp("m1.pb") + " --warmup " + Temp("series3.csv"),
                {Temp("series3.csv") + ": 3 columns (dimensions), but the model's input (" +
                 Temp("m1.pb") + ") needs 1"});
  // A model file whose readout does not fit its reservoir.
  direx::Model proto = LoadModelFile(Temp("m1.pb"));
  proto.mutable_esn()->mutable_w_out()->set_cols(7);
  SaveModel(proto, Temp("bad.pb"));
  ExpectBadFile("regenerate --model " + Temp("bad.pb") + " --warmup " + Temp("series1.csv"),
                {Temp("bad.pb") + ": esn.w_out"});
  // Not a model at all.
  ExpectBadFile("regenerate --model " + Temp("series1.csv") + " --warmup " + Temp("series1.csv"),
                {"model file " + Temp("series1.csv")});
}

}  // namespace
}  // namespace direx::learner
