#include "learner/model_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "learner/signals.h"

namespace direx::learner {
namespace {

template <typename F>
void ExpectThrowsNaming(F f, const std::string& name) {
  try {
    f();
    FAIL() << "no exception; expected one naming " << name;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

EsnParams Params(double density) {
  EsnParams p;
  p.reservoir_size = 40;
  p.density = density;
  p.leak_rate = 0.5;
  p.bias_scaling = 0.3;
  p.readout_uses_input = true;
  p.input_distribution = Distribution::kNormal;
  p.seed = 21;
  return p;
}

TEST(ModelIo, EsnRoundTripIsBitExactDenseAndSparse) {
  for (double density : {1.0, 0.2}) {
    const EsnModel m = TrainPredictor(MakeReservoir(Params(density)), Sine(500, 17.0));
    direx::EsnModel proto;
    ToProto(m, &proto);
    const EsnModel back = EsnFromProto(proto);
    EXPECT_EQ(back.is_sparse(), m.is_sparse());
    EXPECT_EQ(Eigen::MatrixXd(back.W_sparse), Eigen::MatrixXd(m.W_sparse));
    // A loaded model gets the same fast layout.
    EXPECT_STREQ(RecurrentKernel(back), RecurrentKernel(m));
    if (m.is_sparse() || HasAvx2Fma()) {  // dense-float needs AVX2
      EXPECT_STRNE(RecurrentKernel(back), m.is_sparse() ? "sparse-compressed" : "dense");
    }
    EXPECT_EQ(back.W, m.W);
    EXPECT_EQ(back.W_in, m.W_in);
    EXPECT_EQ(back.b, m.b);
    EXPECT_EQ(back.W_out, m.W_out);
    EXPECT_EQ(back.params.leak_rate, m.params.leak_rate);
    EXPECT_EQ(back.params.input_distribution, Distribution::kNormal);
    // Same trajectory, bit for bit.
    EsnState a = MakeState(m), b = MakeState(back);
    Eigen::MatrixXd ya(1, 50), yb(1, 50);
    a.y(0) = b.y(0) = 0.3;
    Generate(m, a, ya);
    Generate(back, b, yb);
    EXPECT_EQ(ya, yb);
  }
}

TEST(ModelIo, ConceptorNetworkRoundTripThroughAFile) {
  const EsnModel res = MakeReservoir(Params(1.0));
  const ConceptorNetwork net = LoadPatterns(res, {Sine(800, 8.83), Periodic5(800, 3, false)},
                                            {"sine", "p5"}, {10.0, 30.0}, LoadingParams{});
  direx::Model proto;
  proto.set_robot_id(7);
  proto.set_version(3);
  ToProto(net, &proto);
  const std::string path = ::testing::TempDir() + "/direx_model_io_test.pb";
  SaveModel(proto, path);
  const direx::Model loaded = LoadModelFile(path);
  std::remove(path.c_str());
  EXPECT_EQ(loaded.robot_id(), 7u);
  EXPECT_EQ(loaded.version(), 3u);
  const ConceptorNetwork back = NetworkFromProto(loaded);
  EXPECT_EQ(back.W, net.W);
  EXPECT_EQ(back.W_out, net.W_out);
  ASSERT_EQ(back.primitives.size(), 2u);
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_EQ(back.primitives[j].name, net.primitives[j].name);
    EXPECT_EQ(back.primitives[j].aperture, net.primitives[j].aperture);
    EXPECT_EQ(back.primitives[j].C, net.primitives[j].C);
    EXPECT_EQ(back.primitives[j].R, net.primitives[j].R);
  }
  ConceptorState a = MakeConceptorState(net), b = MakeConceptorState(back);
  a.x.setConstant(0.1);
  b.x.setConstant(0.1);
  Eigen::MatrixXd ya(1, 40), yb(1, 40);
  Regenerate(net, a, ya);
  Regenerate(back, b, yb);
  EXPECT_EQ(ya, yb);
}

TEST(ModelIo, IncrementalNetworkRoundTrip) {
  ConceptorNetwork net;
  net.reservoir = MakeReservoir(Params(0.2));
  LoadIncrementally(net, Sine(800, 8.83), "sine", 10.0, LoadingParams{});
  direx::Model proto;
  ToProto(net, &proto);
  const ConceptorNetwork back = NetworkFromProto(proto);
  EXPECT_TRUE(back.incremental());
  EXPECT_EQ(back.D, net.D);
}

TEST(ModelIo, LoadingConfigKeepsDefaultsForZeroFields) {
  direx::LoadingConfig c;
  c.set_ridge_out(1e-5);
  const LoadingParams p = FromProto(c);
  EXPECT_EQ(p.washout, LoadingParams{}.washout);
  EXPECT_EQ(p.ridge_W, LoadingParams{}.ridge_W);
  EXPECT_EQ(p.ridge_out, 1e-5);
  c.set_ridge_w(-1.0);
  ExpectThrowsNaming([&] { FromProto(c); }, "loading.ridge_w");
}

TEST(ModelIo, FreeSpaceThresholdUnsetKeepsTheDefaultAndZeroMeansJaegersRule) {
  direx::LoadingConfig c;
  EXPECT_EQ(FromProto(c).free_space_threshold, LoadingParams{}.free_space_threshold);
  c.set_free_space_threshold(0.0);  // explicit 0 = F = I - A, not "unset"
  EXPECT_EQ(FromProto(c).free_space_threshold, 0.0);
  c.set_free_space_threshold(0.25);
  EXPECT_EQ(FromProto(c).free_space_threshold, 0.25);
  c.set_free_space_threshold(1.0);
  ExpectThrowsNaming([&] { FromProto(c); }, "loading.free_space_threshold");
}

TEST(ModelIo, BadMessagesNameTheField) {
  const EsnModel m = TrainPredictor(MakeReservoir(Params(1.0)), Sine(500, 17.0));
  direx::EsnModel good;
  ToProto(m, &good);
  {
    direx::EsnModel bad = good;
    bad.mutable_w_in()->mutable_data()->RemoveLast();
    ExpectThrowsNaming([&] { EsnFromProto(bad); }, "esn.w_in");
  }
  {
    direx::EsnModel bad = good;
    bad.mutable_w_out()->set_cols(3);
    bad.mutable_w_out()->mutable_data()->Truncate(3);
    ExpectThrowsNaming([&] { EsnFromProto(bad); }, "esn.w_out");
  }
  {
    direx::EsnModel bad = good;
    bad.mutable_w_dense()->set_data(5, std::nan(""));
    ExpectThrowsNaming([&] { EsnFromProto(bad); }, "esn.w_dense");
  }
  {
    direx::EsnModel bad = good;
    bad.mutable_params()->set_leak_rate(0.0);
    ExpectThrowsNaming([&] { EsnFromProto(bad); }, "leak_rate");
  }
  {
    direx::EsnModel bad = good;
    bad.add_bias(1.0);
    ExpectThrowsNaming([&] { EsnFromProto(bad); }, "esn.bias");
  }
  direx::Model model;
  ExpectThrowsNaming([&] { NetworkFromProto(model); }, "model.esn");
  EXPECT_THROW(LoadModelFile("/nonexistent/direx.pb"), std::runtime_error);
}

}  // namespace
}  // namespace direx::learner
