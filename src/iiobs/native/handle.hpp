// One model and its own data for the engine: Pinocchio's C++ side of a native handle.
#pragma once

#include <pinocchio/multibody.hpp>

#include <cstdint>
#include <vector>

namespace iiobs {

struct Handle {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::Data::Matrix6x jacobian;
  Eigen::VectorXd cfg;  // Pinocchio's configuration (nq) of the last coordinates
  // coordinates (nv) -> configuration: a plain entry, or a continuous joint's (cos, sin)
  std::vector<int> plain_q, plain_v, cs_q, cs_v;

  explicit Handle(const pinocchio::Model& m)
      : model(m), data(m), jacobian(pinocchio::Data::Matrix6x::Zero(6, m.nv)), cfg(m.nq) {
    for (pinocchio::JointIndex j = 1; j < (pinocchio::JointIndex)m.njoints; ++j) {
      const int iq = m.idx_qs[j], iv = m.idx_vs[j];
      if (m.nqs[j] == 2) {
        cs_q.push_back(iq);
        cs_v.push_back(iv);
      } else {
        for (int i = 0; i < m.nqs[j]; ++i) {
          plain_q.push_back(iq + i);
          plain_v.push_back(iv + i);
        }
      }
    }
  }

  const Eigen::VectorXd& configure(const double* q) {
    for (std::size_t i = 0; i < plain_q.size(); ++i) cfg[plain_q[i]] = q[plain_v[i]];
    for (std::size_t i = 0; i < cs_q.size(); ++i) {
      cfg[cs_q[i]] = std::cos(q[cs_v[i]]);
      cfg[cs_q[i] + 1] = std::sin(q[cs_v[i]]);
    }
    return cfg;
  }
};

inline Handle& H(std::int64_t h) { return *reinterpret_cast<Handle*>(h); }

}  // namespace iiobs
