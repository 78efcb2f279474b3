// The compiled IK + feed-forward of one control tick and the env's estimator (mahru_gym.native,
// opt-in: SimConfig native_ik / the env's `native_ik`): ports of
// mahru_gym.control.ik.WholeBodyIK.solve, mahru_gym.control.feedforward.Feedforward.torques and
// the forward kinematics of mahru_gym.envs.observations.Estimator on Pinocchio's C++ API, through
// pybind11.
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
template <typename T>
using CRef = Eigen::Ref<const T>;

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
    // the sizes checked here: with -DNDEBUG neither Eigen nor Pinocchio asserts them later
    if (model_.nq < 7 || model_.nv < N_TASK)
      throw std::invalid_argument("the model needs a free flyer and the 12 leg joints");
    if (q_init.size() != model_.nq) throw std::invalid_argument("q_init has the wrong size");
    if (q_lo.size() != q_hi.size() || q_lo.size() != N_TASK - 6)
      throw std::invalid_argument("q_lo and q_hi must have one entry per leg joint (12)");
    if (leg_q0 < 7 || leg_q0 + q_lo.size() > model_.nq)
      throw std::invalid_argument("the leg joints' q block is outside the model's q");
    for (int f : {fid_l, fid_r, fid_p})
      if (f < 0 || f >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("a frame id is outside the model's frames");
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
  // (the arguments as Eigen::Ref: NumPy's float64 C-order arrays are read in place, not copied)
  py::tuple solve(const CRef<Vec3>& p_com_in, const CRef<Vec3>& p_l_in, const CRef<RowMat3>& R_l_in,
                  const CRef<Vec3>& p_r_in, const CRef<RowMat3>& R_r_in,
                  const CRef<RowMat3>& R_p_in, const CRef<Vec>& xdot_in,
                  const CRef<Vec>& xddot_in, double alpha) {
    if (xdot_in.size() != N_TASK || xddot_in.size() != N_TASK)
      throw std::invalid_argument("xdot and xddot must have 18 entries");
    const Vec3 p_com = p_com_in, p_l = p_l_in, p_r = p_r_in;
    const RowMat3 R_l = R_l_in, R_r = R_r_in, R_p = R_p_in;
    const Vec xdot = xdot_in, xddot = xddot_in;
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

// The env's estimator (mahru_gym.envs.observations.Estimator.kinematics and the frames of its
// ft_zmp): forward kinematics of the nominal model from the encoders and the IMU, in one call.
class EstimatorCore {
 public:
  EstimatorCore(const std::string& model_str, const Eigen::VectorXi& leg_q,
                const Eigen::VectorXi& leg_v, int fid_l, int fid_r, int ft_l, int ft_r,
                const Vec3& foot_com_l, const Vec3& foot_com_r)
      : leg_q_(leg_q), leg_v_(leg_v), fid_{fid_l, fid_r}, ft_{ft_l, ft_r},
        foot_com_{foot_com_l, foot_com_r} {
    model_.loadFromString(model_str);
    data_ = pinocchio::Data(model_);
    if (model_.nq < 7 || model_.nv < 6) throw std::invalid_argument("the model needs a free flyer");
    if (leg_q.size() != leg_v.size()) throw std::invalid_argument("leg_q and leg_v differ in size");
    for (int k = 0; k < leg_q.size(); ++k)
      if (leg_q[k] < 7 || leg_q[k] >= model_.nq || leg_v[k] < 6 || leg_v[k] >= model_.nv)
        throw std::invalid_argument("a leg index is outside the model's q or v");
    for (int f : {fid_l, fid_r, ft_l, ft_r})
      if (f < 0 || f >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("a frame id is outside the model's frames");
    q_ = Vec::Zero(model_.nq);
    v_ = Vec::Zero(model_.nv);
  }

  // -> (48,): CoM (3), CoM velocity (3), per sole (left, right) position (3), yaw, linear
  // velocity (3) of the frame origin in world axes; per ankle F/T site (left, right) its
  // rotation (9, row-major) and position (3) and the foot's CoM x, y (2), world axes
  Vec kinematics(const CRef<Vec>& q_rest, const CRef<Eigen::Vector4d>& quat_wxyz,
                 const CRef<Vec3>& gyro, const CRef<Vec>& q_leg, const CRef<Vec>& qd_leg) {
    if (q_rest.size() != model_.nq) throw std::invalid_argument("q_rest has the wrong size");
    if (q_leg.size() != leg_q_.size() || qd_leg.size() != leg_q_.size())
      throw std::invalid_argument("q_leg / qd_leg have the wrong size");
    q_ = q_rest;
    q_.head<3>().setZero();
    q_[3] = quat_wxyz[1];
    q_[4] = quat_wxyz[2];
    q_[5] = quat_wxyz[3];
    q_[6] = quat_wxyz[0];
    v_.setZero();
    v_.segment<3>(3) = gyro;  // free-flyer angular velocity in the base (IMU) frame
    for (int k = 0; k < leg_q_.size(); ++k) {
      q_[leg_q_[k]] = q_leg[k];
      v_[leg_v_[k]] = qd_leg[k];
    }
    pinocchio::centerOfMass(model_, data_, q_, v_, false);  // first-order kinematics inside
    Vec out(48);
    out.segment<3>(0) = data_.com[0];
    out.segment<3>(3) = data_.vcom[0];
    for (int k = 0; k < 2; ++k) {
      const auto& oMf = pinocchio::updateFramePlacement(model_, data_, fid_[k]);
      const auto& r = oMf.rotation();
      out.segment<3>(6 + 7 * k) = oMf.translation();
      out[9 + 7 * k] = std::atan2(r(1, 0), r(0, 0));
      out.segment<3>(10 + 7 * k) = pinocchio::getFrameVelocity(model_, data_, fid_[k], LWA).linear();
    }
    for (int k = 0; k < 2; ++k) {
      const auto& oMf = pinocchio::updateFramePlacement(model_, data_, ft_[k]);
      const RowMat3 r = oMf.rotation();
      const Vec3 p = oMf.translation();
      const Vec3 c = p + oMf.rotation() * foot_com_[k];
      out.segment<9>(20 + 14 * k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(r.data());
      out.segment<3>(29 + 14 * k) = p;
      out.segment<2>(32 + 14 * k) = c.head<2>();
    }
    return out;
  }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  Eigen::VectorXi leg_q_, leg_v_;
  int fid_[2], ft_[2];
  Vec3 foot_com_[2];
  Vec q_, v_;
};

PYBIND11_MODULE(ik_core, m) {
  py::class_<IkCore>(m, "IkCore")
      .def(py::init<const std::string&, const Vec&, int, int, int, int, const Vec&, const Vec&,
                    int, double, double, bool, double>())
      .def("reset", &IkCore::reset)
      .def("solve", &IkCore::solve);
  py::class_<EstimatorCore>(m, "EstimatorCore")
      .def(py::init<const std::string&, const Eigen::VectorXi&, const Eigen::VectorXi&, int, int,
                    int, int, const Vec3&, const Vec3&>())
      .def("kinematics", &EstimatorCore::kinematics);
}
