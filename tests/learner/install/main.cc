// Trains an ESN, saves and reloads it through the model files, and checks
// that the reloaded model generates the same, accurate continuation.
#include <cmath>
#include <cstdio>

#include "learner/esn.h"
#include "learner/metrics.h"
#include "learner/model_io.h"
#include "learner/signals.h"

namespace dl = direx::learner;

int main(int argc, char** argv) {
  if (argc != 2) return 3;
  dl::EsnParams p;
  p.leak_rate = 1.0;
  p.spectral_radius = 0.8;
  p.input_scaling = 0.2;
  p.bias_scaling = 0.2;
  p.ridge = 1e-10;
  p.readout_uses_input = true;
  p.seed = 4;
  const Eigen::RowVectorXd s = dl::Sine(1300, 12.9);
  dl::EsnState state;
  const dl::EsnModel model = dl::TrainPredictor(dl::MakeReservoir(p), s.leftCols(1000), &state);
  direx::Model proto;
  dl::ToProto(model, proto.mutable_esn());
  dl::SaveModel(proto, argv[1]);
  const dl::EsnModel back = dl::EsnFromProto(dl::LoadModelFile(argv[1]).esn());
  dl::EsnState state2 = state;
  state.y = state2.y = s.col(999);
  Eigen::MatrixXd a(1, 300), b(1, 300);
  dl::Generate(model, state, a);
  dl::Generate(back, state2, b);
  const double e = dl::Nrmse(s.segment(1000, 300), a);
  std::printf("installed direx learner: NRMSE over 300 generated steps %.3g, reload %s\n", e,
              a == b ? "identical" : "DIFFERENT");
  return (e < 1e-3 && a == b) ? 0 : 1;
}
