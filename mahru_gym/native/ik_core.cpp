// The compiled IK + feed-forward of one control tick (mahru_gym.native, opt-in: SimConfig
// native_ik / the env's `native_ik`): a port of mahru_gym.control.ik.WholeBodyIK.solve and
// mahru_gym.control.feedforward.Feedforward.torques on Pinocchio's C++ API, through pybind11.
// The Pinocchio model is the package's own (`load_pinocchio()`, serialised with
// `Model.saveToString`), so both paths solve on one model built from the one MJCF. The same steps
// in the same order as the Python code; the LU is Eigen's partial-pivot one instead of LAPACK's
// dgetrf (the same algorithm, other rounding: the two agree to about 1e-13, tests/test_native.py).
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/spatial.hpp>

#include <Eigen/LU>
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace py = pybind11;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
constexpr int N_TASK = 18;
const auto LWA = pinocchio::LOCAL_WORLD_ALIGNED;

class IkCore {
 public:
  IkCore(const std::string& model_str, const Vec& q_init, int fid_l, int fid_r, int fid_p,
         int leg_q0, const Vec& q_lo, const Vec& q_hi, int iterations, double damping,
         double singular_ratio, bool feedforward, double eps_load)
      : fid_l_(fid_l), fid_r_(fid_r), fid_p_(fid_p), leg_q0_(leg_q0), q_lo_(q_lo), q_hi_(q_hi),
        iterations_(iterations), damping_(damping), singular_ratio_(singular_ratio),
        feedforward_(feedforward), eps_load_(eps_load) {
    if (iterations < 1) throw std::invalid_argument("iterations must be >= 1");
    model_.loadFromString(model_str);
    data_ = pinocchio::Data(model_);
    data_ff_ = pinocchio::Data(model_);
    q_ = q_init;
    jac_ = Mat::Zero(N_TASK, model_.nv);
    frame_jac_ = Mat::Zero(6, model_.nv);
    zero_nv_ = Vec::Zero(model_.nv);
    q_next_ = Vec::Zero(model_.nq);
  }

  // a new start (a new controller on the same model): the IK state only
  void reset(const Vec& q) {
    if (q.size() != model_.nq) throw std::invalid_argument("q has the wrong size");
    q_ = q;
    kin_valid_ = false;
  }

  // one tick: targets -> (q, v, a, residual, limited, tau_ff[nv - 6])
  py::tuple solve(const Vec3& p_com, const Vec3& p_l, const RowMat3& R_l, const Vec3& p_r,
                  const RowMat3& R_r, const RowMat3& R_p, const Vec& xdot, const Vec& xddot,
                  double alpha) {
    const int nv = model_.nv;
    Vec q = q_;
    Vec dq = Vec::Zero(nv);
    for (int it = 0; it < iterations_; ++it) {
      if (it > 0 || !kin_valid_) kinematics(q);
      dq.head<N_TASK>() = solve_tasks(errors(p_com, p_l, R_l, p_r, R_r, R_p));
      pinocchio::integrate(model_, q, dq, q_next_);
      q = q_next_;
    }
    if (!q.allFinite()) {
      kin_valid_ = false;
      Vec nan = Vec::Constant(nv, NAN);
      return py::make_tuple(q_, nan, nan, INFINITY, false, Vec::Constant(nv - 6, NAN));
    }
    auto legs = q.segment(leg_q0_, q_lo_.size());
    bool limited = ((legs - q_lo_).minCoeff() < 0.0) || ((q_hi_ - legs).minCoeff() < 0.0);
    if (limited) legs = legs.cwiseMax(q_lo_).cwiseMin(q_hi_);
    kinematics(q);
    kin_valid_ = true;
    Vec err = errors(p_com, p_l, R_l, p_r, R_r, R_p);
    double residual = std::sqrt(err.dot(err));
    Vec v = Vec::Zero(nv), a = Vec::Zero(nv);
    v.head<N_TASK>() = solve_tasks(xdot);
    a.head<N_TASK>() = solve_tasks(xddot - drift(q, v));
    q_ = q;
    Vec tau = feedforward_ ? feedforward(q, v, a, alpha) : Vec::Zero(nv - 6);
    return py::make_tuple(q, v, a, residual, limited, tau);
  }

 private:
  void kinematics(const Vec& q) {
    pinocchio::computeJointJacobians(model_, data_, q);
    pinocchio::updateFramePlacements(model_, data_);
    jac_.topRows<3>() = pinocchio::jacobianCenterOfMass(model_, data_, false);
    Mat& J = frame_jac_;  // zeroed first: getFrameJacobian fills the supporting joints only
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_l_, LWA, J);
    jac_.middleRows<6>(3) = J;
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_r_, LWA, J);
    jac_.middleRows<6>(9) = J;
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_p_, LWA, J);
    jac_.middleRows<3>(15) = J.bottomRows<3>();  // the pelvis: angular rows only
    com_ = data_.com[0];
    const auto &lf = data_.oMf[fid_l_], &rf = data_.oMf[fid_r_], &pf = data_.oMf[fid_p_];
    p_lf_ = lf.translation();
    rt_lf_ = lf.rotation().transpose();
    p_rf_ = rf.translation();
    rt_rf_ = rf.rotation().transpose();
    rt_pf_ = pf.rotation().transpose();
    lu_.compute(jac_.leftCols<N_TASK>());
    Vec piv = lu_.matrixLU().diagonal().cwiseAbs();
    singular_ = !(piv.minCoeff() >= singular_ratio_ * piv.maxCoeff());
  }

  Vec errors(const Vec3& p_com, const Vec3& p_l, const RowMat3& R_l, const Vec3& p_r,
             const RowMat3& R_r, const RowMat3& R_p) const {
    Vec e(N_TASK);
    e.segment<3>(0) = p_com - com_;
    e.segment<3>(3) = p_l - p_lf_;
    e.segment<3>(6) = pinocchio::log3(Mat3(R_l * rt_lf_));
    e.segment<3>(9) = p_r - p_rf_;
    e.segment<3>(12) = pinocchio::log3(Mat3(R_r * rt_rf_));
    e.segment<3>(15) = pinocchio::log3(Mat3(R_p * rt_pf_));
    return e;
  }

  Vec solve_tasks(const Vec& rhs) const {
    if (!singular_) return lu_.solve(rhs);
    Mat js = jac_.leftCols<N_TASK>();
    Mat A = js.transpose() * js + damping_ * Mat::Identity(N_TASK, N_TASK);
    return A.lu().solve(js.transpose() * rhs);
  }

  Vec drift(const Vec& q, const Vec& v) {
    Vec out(N_TASK);
    pinocchio::centerOfMass(model_, data_, q, v, zero_nv_, false);
    out.segment<3>(0) = data_.acom[0];
    int k = 0;
    for (int fid : {fid_l_, fid_r_}) {
      auto acc = pinocchio::getFrameClassicalAcceleration(model_, data_, fid, LWA);
      out.segment<3>(3 + 6 * k) = acc.linear();
      out.segment<3>(6 + 6 * k) = acc.angular();
      ++k;
    }
    out.segment<3>(15) = pinocchio::getFrameClassicalAcceleration(model_, data_, fid_p_, LWA).angular();
    return out;
  }

  Vec feedforward(const Vec& q, const Vec& v, const Vec& a, double alpha) {
    Vec tau = pinocchio::rnea(model_, data_ff_, q, v, a);
    tau += model_.damping.cwiseProduct(v);
    const auto jl = jac_.middleRows<6>(3);  // views of the IK's sole Jacobians at q
    const auto jr = jac_.middleRows<6>(9);
    Eigen::Matrix<double, 6, 6> al = jl.leftCols<6>().transpose(), ar = jr.leftCols<6>().transpose();
    Eigen::Matrix<double, 6, 1> tb = tau.head<6>(), fl = Eigen::Matrix<double, 6, 1>::Zero(),
                                fr = Eigen::Matrix<double, 6, 1>::Zero();
    if (alpha >= 1.0 - eps_load_) {
      fl = al.partialPivLu().solve(tb);
    } else if (alpha <= eps_load_) {
      fr = ar.partialPivLu().solve(tb);
    } else {
      Eigen::Matrix<double, 6, 6> m = alpha * (al * al.transpose()) + (1.0 - alpha) * (ar * ar.transpose());
      Eigen::Matrix<double, 6, 1> y = m.partialPivLu().solve(tb);
      fl = alpha * (al.transpose() * y);
      fr = (1.0 - alpha) * (ar.transpose() * y);
    }
    Vec out = tau - jl.transpose() * fl - jr.transpose() * fr;
    return out.tail(model_.nv - 6);
  }

  pinocchio::Model model_;
  pinocchio::Data data_, data_ff_;
  int fid_l_, fid_r_, fid_p_, leg_q0_;
  Vec q_lo_, q_hi_;
  int iterations_;
  double damping_, singular_ratio_;
  bool feedforward_;
  double eps_load_;  // mahru_gym.control.feedforward.EPS: a load fraction this close to 0 or 1
  Vec q_, zero_nv_, q_next_;
  Mat jac_, frame_jac_;
  Eigen::PartialPivLU<Mat> lu_;
  bool singular_ = false, kin_valid_ = false;
  Vec3 com_, p_lf_, p_rf_;
  Mat3 rt_lf_, rt_rf_, rt_pf_;
};

PYBIND11_MODULE(ik_core, m) {
  py::class_<IkCore>(m, "IkCore")
      .def(py::init<const std::string&, const Vec&, int, int, int, int, const Vec&, const Vec&,
                    int, double, double, bool, double>())
      .def("reset", &IkCore::reset)
      .def("solve", &IkCore::solve);
}
