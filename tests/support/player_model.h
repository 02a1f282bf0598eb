// A small conceptor network that direx-player can load, for tests and benchmarks that
// need a player to play without running the trainer first: a random reservoir of
// `reservoir` units driven by [x_t; y_(t-1)], a random readout, and `primitives`
// random diagonal conceptors. It plays something (not a behaviour anyone trained);
// link direx_learner to use it.
#pragma once

#include <random>

#include "direx/idl/model.pb.h"
#include "learner/model_io.h"

namespace direx::testing {

inline learner::ConceptorNetwork SmallPlayerNetwork(int sensors, int motors, int reservoir,
                                                    uint64_t seed, int primitives = 2) {
  learner::EsnParams p;
  p.reservoir_size = reservoir;
  p.input_size = sensors + motors;
  p.output_size = motors;
  p.spectral_radius = 0.8;
  p.input_scaling = 0.5;
  p.bias_scaling = 0.2;
  p.seed = seed;
  learner::ConceptorNetwork net;
  net.reservoir = learner::MakeReservoir(p);
  net.W = net.reservoir.W;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> weight(-0.5, 0.5), gain(0.2, 1.0);
  net.W_out = Eigen::MatrixXd::NullaryExpr(motors, reservoir, [&] { return weight(rng); });
  for (int k = 0; k < primitives; ++k) {
    learner::Primitive prim;
    prim.name = "p" + std::to_string(k);
    prim.C = Eigen::VectorXd::NullaryExpr(reservoir, [&] { return gain(rng); }).asDiagonal();
    prim.R = prim.C;
    net.primitives.push_back(prim);
  }
  return net;
}

inline Model SmallPlayerModel(uint32_t robot, int sensors, int motors, int reservoir, uint64_t seed,
                              uint64_t version = 1, int primitives = 2) {
  Model m;
  learner::ToProto(SmallPlayerNetwork(sensors, motors, reservoir, seed, primitives), &m);
  m.set_robot_id(robot);
  m.set_version(version);
  return m;
}

}  // namespace direx::testing
