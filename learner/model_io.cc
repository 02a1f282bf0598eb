#include "learner/model_io.h"

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace direx::learner {
namespace {

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

void MatrixToProto(const Eigen::MatrixXd& m, direx::Matrix* out) {
  out->set_rows(static_cast<uint32_t>(m.rows()));
  out->set_cols(static_cast<uint32_t>(m.cols()));
  auto* data = out->mutable_data();
  data->Reserve(static_cast<int>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) data->Add(m(i, j));
}

Eigen::MatrixXd MatrixFromProto(const direx::Matrix& m, const std::string& field) {
  Require(static_cast<uint64_t>(m.data_size()) == static_cast<uint64_t>(m.rows()) * m.cols(),
          field + ": data size does not match rows * cols");
  Eigen::MatrixXd out(m.rows(), m.cols());
  int k = 0;
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (Eigen::Index j = 0; j < out.cols(); ++j) out(i, j) = m.data(k++);
  CheckFinite(out, field);
  return out;
}

void RequireShape(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols,
                  const std::string& field) {
  Require(m.rows() == rows && m.cols() == cols,
          field + ": expected " + std::to_string(rows) + " x " + std::to_string(cols) + ", got " +
              std::to_string(m.rows()) + " x " + std::to_string(m.cols()));
}

direx::Distribution DistToProto(Distribution d) {
  return d == Distribution::kNormal ? direx::DISTRIBUTION_NORMAL : direx::DISTRIBUTION_UNIFORM;
}
Distribution DistFromProto(direx::Distribution d) {
  return d == direx::DISTRIBUTION_NORMAL ? Distribution::kNormal : Distribution::kUniform;
}

}  // namespace

void ToProto(const EsnParams& p, direx::EsnParams* out) {
  out->set_reservoir_size(static_cast<uint32_t>(p.reservoir_size));
  out->set_input_size(static_cast<uint32_t>(p.input_size));
  out->set_output_size(static_cast<uint32_t>(p.output_size));
  out->set_spectral_radius(p.spectral_radius);
  out->set_leak_rate(p.leak_rate);
  out->set_input_scaling(p.input_scaling);
  out->set_bias_scaling(p.bias_scaling);
  out->set_density(p.density);
  out->set_ridge(p.ridge);
  out->set_washout(static_cast<uint32_t>(p.washout));
  out->set_seed(p.seed);
  out->set_readout_uses_input(p.readout_uses_input);
  out->set_readout_uses_bias(p.readout_uses_bias);
  out->set_reservoir_distribution(DistToProto(p.reservoir_distribution));
  out->set_input_distribution(DistToProto(p.input_distribution));
  out->set_bias_distribution(DistToProto(p.bias_distribution));
}

EsnParams FromProto(const direx::EsnParams& in) {
  EsnParams p;
  p.reservoir_size = static_cast<int>(in.reservoir_size());
  p.input_size = static_cast<int>(in.input_size());
  p.output_size = static_cast<int>(in.output_size());
  p.spectral_radius = in.spectral_radius();
  p.leak_rate = in.leak_rate();
  p.input_scaling = in.input_scaling();
  p.bias_scaling = in.bias_scaling();
  p.density = in.density();
  p.ridge = in.ridge();
  p.washout = static_cast<int>(in.washout());
  p.seed = in.seed();
  p.readout_uses_input = in.readout_uses_input();
  p.readout_uses_bias = in.readout_uses_bias();
  p.reservoir_distribution = DistFromProto(in.reservoir_distribution());
  p.input_distribution = DistFromProto(in.input_distribution());
  p.bias_distribution = DistFromProto(in.bias_distribution());
  Validate(p);
  return p;
}

LoadingParams FromProto(const direx::LoadingConfig& c) {
  LoadingParams p;
  if (c.washout() > 0) p.washout = static_cast<int>(c.washout());
  Require(c.ridge_w() >= 0, "loading.ridge_w must be >= 0");
  Require(c.ridge_out() >= 0, "loading.ridge_out must be >= 0");
  if (c.ridge_w() > 0) p.ridge_W = c.ridge_w();
  if (c.ridge_out() > 0) p.ridge_out = c.ridge_out();
  p.ridge_D = c.ridge_d();
  if (c.has_free_space_threshold()) {
    Require(c.free_space_threshold() >= 0 && c.free_space_threshold() < 1,
            "loading.free_space_threshold must be in [0, 1)");
    p.free_space_threshold = c.free_space_threshold();
  }
  return p;
}

void ToProto(const EsnModel& m, direx::EsnModel* out) {
  ToProto(m.params, out->mutable_params());
  if (m.is_sparse()) {
    auto* s = out->mutable_w_sparse();
    s->set_rows(static_cast<uint32_t>(m.W_sparse.rows()));
    s->set_cols(static_cast<uint32_t>(m.W_sparse.cols()));
    for (int k = 0; k < m.W_sparse.outerSize(); ++k)
      for (SparseMatrix::InnerIterator it(m.W_sparse, k); it; ++it) {
        s->add_row(static_cast<uint32_t>(it.row()));
        s->add_col(static_cast<uint32_t>(it.col()));
        s->add_value(it.value());
      }
  } else {
    MatrixToProto(m.W, out->mutable_w_dense());
  }
  MatrixToProto(m.W_in, out->mutable_w_in());
  for (Eigen::Index i = 0; i < m.b.size(); ++i) out->add_bias(m.b(i));
  if (m.is_trained()) MatrixToProto(m.W_out, out->mutable_w_out());
}

EsnModel EsnFromProto(const direx::EsnModel& in) {
  Require(in.has_params(), "esn.params: missing");
  EsnModel m;
  m.params = FromProto(in.params());
  const int n = m.params.reservoir_size;
  if (in.has_w_sparse()) {
    const auto& s = in.w_sparse();
    Require(s.rows() == static_cast<uint32_t>(n) && s.cols() == static_cast<uint32_t>(n),
            "esn.w_sparse: expected reservoir_size x reservoir_size");
    Require(s.row_size() == s.col_size() && s.row_size() == s.value_size(),
            "esn.w_sparse: row, col and value must have the same length");
    std::vector<Eigen::Triplet<double>> triplets;
    for (int k = 0; k < s.row_size(); ++k) {
      Require(s.row(k) < s.rows() && s.col(k) < s.cols(), "esn.w_sparse: index out of range");
      Require(std::isfinite(s.value(k)), "esn.w_sparse contains NaN or Inf");
      triplets.emplace_back(s.row(k), s.col(k), s.value(k));
    }
    m.W_sparse.resize(n, n);
    m.W_sparse.setFromTriplets(triplets.begin(), triplets.end());
    m.W_sparse.makeCompressed();
  } else {
    Require(in.has_w_dense(), "esn: neither w_dense nor w_sparse is set");
    m.W = MatrixFromProto(in.w_dense(), "esn.w_dense");
    RequireShape(m.W, n, n, "esn.w_dense");
  }
  PrepareKernels(m);  // the same layouts as the saved model had, so the same bits
  m.W_in = MatrixFromProto(in.w_in(), "esn.w_in");
  RequireShape(m.W_in, n, m.params.input_size, "esn.w_in");
  Require(in.bias_size() == n, "esn.bias: expected reservoir_size values");
  m.b.resize(n);
  for (int i = 0; i < n; ++i) m.b(i) = in.bias(i);
  CheckFinite(m.b, "esn.bias");
  if (in.has_w_out() && in.w_out().rows() > 0) {
    m.W_out = MatrixFromProto(in.w_out(), "esn.w_out");
    RequireShape(m.W_out, m.params.output_size, m.feature_size(), "esn.w_out");
  }
  return m;
}

void ToProto(const ConceptorNetwork& net, direx::Model* out) {
  ToProto(net.reservoir, out->mutable_esn());
  if (net.W.size() > 0) MatrixToProto(net.W, out->mutable_esn()->mutable_w_loaded());
  if (net.D.size() > 0) MatrixToProto(net.D, out->mutable_esn()->mutable_d_incremental());
  if (net.W_out.size() > 0) MatrixToProto(net.W_out, out->mutable_esn()->mutable_w_out_conceptor());
  out->clear_primitives();
  for (size_t i = 0; i < net.primitives.size(); ++i) {
    const Primitive& p = net.primitives[i];
    auto* pp = out->add_primitives();
    pp->set_id(static_cast<uint32_t>(i));
    pp->set_name(p.name);
    pp->set_aperture(p.aperture);
    MatrixToProto(p.C, pp->mutable_conceptor());
    MatrixToProto(p.R, pp->mutable_correlation());
    pp->set_nrmse(p.nrmse);
  }
}

ConceptorNetwork NetworkFromProto(const direx::Model& in) {
  Require(in.has_esn(), "model.esn: missing");
  ConceptorNetwork net;
  net.reservoir = EsnFromProto(in.esn());
  const int n = net.size();
  const auto& e = in.esn();
  if (e.has_w_loaded() && e.w_loaded().rows() > 0) {
    net.W = MatrixFromProto(e.w_loaded(), "esn.w_loaded");
    RequireShape(net.W, n, n, "esn.w_loaded");
  }
  if (e.has_d_incremental() && e.d_incremental().rows() > 0) {
    net.D = MatrixFromProto(e.d_incremental(), "esn.d_incremental");
    RequireShape(net.D, n, n, "esn.d_incremental");
  }
  Require(net.W.size() == 0 || net.D.size() == 0, "esn: w_loaded and d_incremental are exclusive");
  if (e.has_w_out_conceptor() && e.w_out_conceptor().rows() > 0) {
    net.W_out = MatrixFromProto(e.w_out_conceptor(), "esn.w_out_conceptor");
    // A pattern generator reads out its input; a sensor-driven network
    // (learner/primitives.h) reads out its outputs.
    const int out_size = net.reservoir.params.output_size;
    const int rows =
        out_size > 0 && net.W_out.rows() == out_size ? out_size : net.reservoir.params.input_size;
    RequireShape(net.W_out, rows, n, "esn.w_out_conceptor");
  }
  for (int i = 0; i < in.primitives_size(); ++i) {
    const auto& pp = in.primitives(i);
    const std::string field = "primitives[" + std::to_string(i) + "]";
    Primitive p;
    p.name = pp.name();
    p.aperture = pp.aperture();
    Require(std::isfinite(p.aperture) && p.aperture > 0,
            field + ".aperture must be finite and > 0");
    p.C = MatrixFromProto(pp.conceptor(), field + ".conceptor");
    RequireShape(p.C, n, n, field + ".conceptor");
    if (pp.has_correlation() && pp.correlation().rows() > 0) {
      p.R = MatrixFromProto(pp.correlation(), field + ".correlation");
      RequireShape(p.R, n, n, field + ".correlation");
    }
    p.nrmse = pp.nrmse();
    net.primitives.push_back(std::move(p));
  }
  return net;
}

void SaveModel(const direx::Model& model, const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out || !model.SerializeToOstream(&out))
    throw std::runtime_error("cannot write model file " + path);
}

direx::Model LoadModelFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open model file " + path);
  direx::Model model;
  if (!model.ParseFromIstream(&in)) throw std::runtime_error("cannot parse model file " + path);
  return model;
}

}  // namespace direx::learner
