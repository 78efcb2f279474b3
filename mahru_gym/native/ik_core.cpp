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
                const Vec3& foot_com_l, const Vec3& foot_com_r, double foot_weight_l,
                double foot_weight_r)
      : leg_q_(leg_q), leg_v_(leg_v), fid_{fid_l, fid_r}, ft_{ft_l, ft_r},
        foot_com_{foot_com_l, foot_com_r}, foot_weight_{foot_weight_l, foot_weight_r} {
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

  // The whole observation of mahru_gym.envs.observations.Estimator.observe (its kinematics,
  // F/T ZMP and `observe`) in one call, the same expressions in the same order:
  //   sensed (49): quat_wxyz 4, gravity direction 3, gyro 3, accel 3, q_leg 12, qd_leg 12,
  //     ankle forces 6 (left xyz, right xyz), ankle torques 6 (the noisy sensor frame);
  //   left_foot, right_foot (4): the planned soles (x, y, z, yaw); com (3), com_vel (>= 2),
  //     zmp (>= 2): the reference sample's;
  //   scalars (17): support (0 double, 1 left, 2 right), stance side (0 left, 1 right), the true
  //     stance sole x, y, yaw, whether the simulator's F/T ZMP is there (1) or not (0: no foot
  //     loaded) and its x, y, the true CoM x, y and its velocity x, y, the gait phase, the
  //     robot's weight [N], the command (3);
  //   prev_action (n); zmp_estimated: the observation's ZMP from `sensed` in the estimated frames
  //     (observation version >= 1), else the simulator's relative to the true stance sole.
  // -> (obs (45 + 26 + n,) float32, clipped; aux (10,): com_error_m (2), com_vel_error (2), the
  //     true ZMP x, y (NaN, NaN where the scalars' flag says no ZMP), plan_sole (4))
  py::tuple observe(const CRef<Vec>& q_rest, const CRef<Vec>& sensed, const CRef<Vec>& left_foot,
                    const CRef<Vec>& right_foot, const CRef<Vec>& com, const CRef<Vec>& com_vel,
                    const CRef<Vec>& zmp, const CRef<Vec>& scalars, const CRef<Vec>& prev_action,
                    bool zmp_estimated) {
    const int n_leg = static_cast<int>(leg_q_.size());
    if (sensed.size() != 4 + 3 + 3 + 3 + 2 * n_leg + 12)
      throw std::invalid_argument("sensed has the wrong size");
    if (left_foot.size() < 4 || right_foot.size() < 4 || com.size() < 3 || com_vel.size() < 2 ||
        zmp.size() < 2)
      throw std::invalid_argument("a reference array is too short");
    if (scalars.size() != 17) throw std::invalid_argument("scalars must have 17 entries");
    const int o_q = 13, o_qd = 13 + n_leg, o_f = 13 + 2 * n_leg, o_t = o_f + 6;
    const Vec k = kinematics(q_rest, sensed.segment<4>(0), sensed.segment<3>(7),
                             sensed.segment(o_q, n_leg), sensed.segment(o_qd, n_leg));
    const int support = static_cast<int>(scalars[0]), side = static_cast<int>(scalars[1]);
    if (support < 0 || support > 2 || (side != 0 && side != 1))
      throw std::invalid_argument("support or side out of range");
    const auto& plan = side == 0 ? left_foot : right_foot;
    const auto& other = side == 0 ? right_foot : left_foot;
    const double px = plan[0], py = plan[1], pz = plan[2], pyaw = plan[3];
    const double pc = std::cos(pyaw), ps = std::sin(pyaw);
    const int so = 6 + 7 * side;  // the measured stance sole in `k`
    const double mx = k[so], my = k[so + 1], mz = k[so + 2], yaw_s = k[so + 3];
    const double mc = std::cos(yaw_s), ms = std::sin(yaw_s);
    const double cx = k[0], cy = k[1], cz = k[2], wx = k[3], wy = k[4], wz = k[5];
    const double sx = k[so + 4], sy = k[so + 5], sz = k[so + 6];
    const double dx = cx - mx, dy = cy - my, vx = wx - sx, vy = wy - sy;
    const double tx = scalars[2], ty = scalars[3], tyaw = scalars[4];
    const double tc = std::cos(tyaw), ts = std::sin(tyaw);
    double zt[2] = {NAN, NAN};  // the true ZMP rel. the true stance sole
    const bool has_true = scalars[5] != 0.0;
    if (has_true) into(tc, ts, scalars[6] - tx, scalars[7] - ty, zt);
    double zo[2] = {0.0, 0.0};
    bool has_obs = has_true;
    if (!zmp_estimated) {
      if (has_true) zo[0] = zt[0], zo[1] = zt[1];
    } else {
      double z[2];
      has_obs = ft_zmp(k, sensed, o_f, o_t, z);
      if (has_obs) into(mc, ms, z[0] - mx, z[1] - my, zo);
    }
    double com_plan[3], cvp[2], zp[2], op[2], tmp[2];
    into(pc, ps, com[0] - px, com[1] - py, com_plan);
    com_plan[2] = com[2] - pz;
    into(pc, ps, com_vel[0], com_vel[1], cvp);
    into(pc, ps, zmp[0] - px, zmp[1] - py, zp);
    into(pc, ps, other[0] - px, other[1] - py, op);
    const double two_pi_phase = 2 * M_PI * scalars[12];
    const double weight = scalars[13];
    const int n_act = static_cast<int>(prev_action.size());
    Vec obs(71 + n_act);
    obs.segment<3>(0) = sensed.segment<3>(4);
    obs.segment<3>(3) = sensed.segment<3>(7);
    for (int i = 0; i < 3; ++i) obs[6 + i] = sensed[10 + i] / GRAVITY;
    obs.segment(9, n_leg) = sensed.segment(o_q, n_leg);
    obs.segment(9 + n_leg, n_leg) = sensed.segment(o_qd, n_leg);
    int o = 9 + 2 * n_leg;
    for (int i = 0; i < 6; ++i) obs[o + i] = sensed[o_f + i] / weight;
    const double tw = 0.1 * weight;
    for (int i = 0; i < 6; ++i) obs[o + 6 + i] = sensed[o_t + i] / tw;
    o += 12;
    obs[o++] = zo[0];
    obs[o++] = zo[1];
    into(mc, ms, dx, dy, tmp);
    obs[o++] = tmp[0];
    obs[o++] = tmp[1];
    obs[o++] = cz - mz;
    into(mc, ms, vx, vy, tmp);
    obs[o++] = tmp[0];
    obs[o++] = tmp[1];
    obs[o++] = wz - sz;
    for (double x : com_plan) obs[o++] = x;
    for (double x : cvp) obs[o++] = x;
    for (double x : zp) obs[o++] = x;
    for (double x : op) obs[o++] = x;
    obs[o++] = wrap_angle(other[3] - pyaw);
    obs[o++] = std::sin(two_pi_phase);
    obs[o++] = std::cos(two_pi_phase);
    for (int i = 0; i < 3; ++i) obs[o++] = i == support ? 1.0 : 0.0;
    for (int i = 0; i < 3; ++i) obs[o++] = scalars[14 + i];
    if (o != 71) throw std::logic_error("observation layout");
    obs.tail(n_act) = prev_action;
    // NaN -> 0, the rest clipped to +-OBS_BOUND in float64, then cast (as `observe`)
    Eigen::VectorXf out(obs.size());
    for (int i = 0; i < obs.size(); ++i) {
      const double x = obs[i];
      out[i] = static_cast<float>(std::isnan(x) ? 0.0 : std::min(std::max(x, -OBS_BOUND), OBS_BOUND));
    }
    Vec aux(10);
    double kp[2], kv[2];
    into(tc, ts, scalars[8] - tx, scalars[9] - ty, kp);
    into(tc, ts, scalars[10], scalars[11], kv);
    aux << kp[0] - com_plan[0], kp[1] - com_plan[1], kv[0] - cvp[0], kv[1] - cvp[1], zt[0], zt[1],
        px, py, pc, ps;
    return py::make_tuple(out, aux);
  }

 private:
  static constexpr double GRAVITY = 9.81, OBS_BOUND = 100.0, FZ_MIN_N = 15.0;

  // a world-plane vector (x, y) in the yaw frame with cos / sin (c, s): `observations._into`
  static void into(double c, double s, double x, double y, double* out) {
    out[0] = c * x + s * y;
    out[1] = -s * x + c * y;
  }

  // `walking.footsteps.wrap_angle`: Python's floored float modulo, then minus pi
  static double wrap_angle(double a) {
    const double m = 2 * M_PI;
    double r = std::fmod(a + M_PI, m);
    if (r != 0.0) {
      if (r < 0.0) r += m;
    } else {
      r = 0.0;
    }
    return r - M_PI;
  }

  // `sim.measure.zmp_of_feet` on the sensed wrenches in the frames of `kinematics`' output `k`
  // (`Estimator.ft_zmp`); false if no foot carries FZ_MIN_N
  bool ft_zmp(const Vec& k, const CRef<Vec>& sensed, int o_f, int o_t, double* out) const {
    double num_x = 0.0, num_y = 0.0, den = 0.0;
    for (int f = 0; f < 2; ++f) {
      const int b = 20 + 14 * f;
      const double *r = k.data() + b, *p = k.data() + b + 9, *c = k.data() + b + 12;
      const double f0 = sensed[o_f + 3 * f], f1 = sensed[o_f + 3 * f + 1],
                   f2 = sensed[o_f + 3 * f + 2];
      const double t0 = sensed[o_t + 3 * f], t1 = sensed[o_t + 3 * f + 1],
                   t2 = sensed[o_t + 3 * f + 2];
      const double w = foot_weight_[f], sole_z = k[8 + 7 * f];
      const double gx = -(r[0] * f0 + r[1] * f1 + r[2] * f2);
      const double gy = -(r[3] * f0 + r[4] * f1 + r[5] * f2);
      const double gzf = -(r[6] * f0 + r[7] * f1 + r[8] * f2 + w);
      const double tx = -(r[0] * t0 + r[1] * t1 + r[2] * t2) - (c[1] - p[1]) * w;
      const double ty = -(r[3] * t0 + r[4] * t1 + r[5] * t2) + (c[0] - p[0]) * w;
      if (gzf < FZ_MIN_N) continue;
      const double h = p[2] - sole_z;
      num_x += (p[0] - (ty + h * gx) / gzf) * gzf;
      num_y += (p[1] + (tx - h * gy) / gzf) * gzf;
      den += gzf;
    }
    if (!(den > 0)) return false;
    out[0] = num_x / den;
    out[1] = num_y / den;
    return true;
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  Eigen::VectorXi leg_q_, leg_v_;
  int fid_[2], ft_[2];
  Vec3 foot_com_[2];
  double foot_weight_[2];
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
                    int, int, const Vec3&, const Vec3&, double, double>())
      .def("kinematics", &EstimatorCore::kinematics)
      .def("observe", &EstimatorCore::observe);
}
