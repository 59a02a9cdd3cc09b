#pragma once
/// The push_t scripted expert: a state-feedback pushing controller on a quasi-static model (push_t.h,
/// "Expert" and "Modes", describes what it does and how well).
///
/// Each control step (Act) runs the current phase; a phase that is done hands over to the next one
/// within the same step, so every step moves the pusher (or holds it still on purpose):
///   kPlan      choose the next push (Plan) and the path to it; hold still when no push helps.
///   kApproach  follow the path's waypoints (block frame, tracked on the moving block) to the push's
///              approach point, for at most kMaxApproachSteps.
///   kPush      push along the contact's inward normal while the predicted useful push length lasts.
///   kRetreat   back off to the approach point, then plan again (or hold when finishing).
///   kHold      stay still; once coverage reaches the stop level the expert finishes here, and plans
///              again if coverage falls back below the resume level.
/// Planning (Plan): candidate contacts along every footprint edge (Candidates: their predicted gain and
/// a clear straight approach), the best few by gain get a path through the visibility graph of corner
/// nodes (PlanPath), and the best gain per control step (path, push and overhead) wins.
///
/// Frames: B is the block (origin at the footprint's centroid), W the world; contacts and paths are
/// stored in B, so they follow the block as it moves.

#include <optional>
#include <string>
#include <vector>

#include "envs/task.h"
#include "tasks/push_t_geometry.h"

namespace difftop {

class PushT;

class PushTExpert : public Expert {
 public:
  /// `task` must outlive the expert.
  explicit PushTExpert(const PushT* task);
  /// Draws the mode (the lever for rotation pushes) and starts planning.
  void Reset(Rng* rng) override;
  /// "bar_left", "bar_right" or "stem".
  std::string mode() const override;
  Eigen::VectorXf Act(const Scene& scene) override;

 private:
  using Vec2 = planar::Vec2;
  using Pose2 = planar::Pose2;

  enum class Phase { kPlan, kApproach, kPush, kRetreat, kHold };

  /// A push: where, which way, how far, and the path that reaches it.
  struct Candidate {
    int edge = -1;
    Vec2 c_B, n_B;  // contact point on the edge and the push direction (the edge's inward normal)
    double tau = 0.0;
    Vec2 q_pre_B;  // pusher centre where the approach ends
    bool has_entry = false;
    Vec2 q_entry_B;  // a point on the approach line well clear of the block
    double u = 0.0, gain = 0.0, score = 0.0;
    std::vector<Vec2> path_B;
  };

  /// What one control step sees: the robot, the block's planar pose X_WB and the pusher's position.
  struct View {
    const Robot& robot;
    Pose2 X;
    Vec2 p_W;
  };

  /// Where a path starts: the pusher's position, or a point stepped straight off the block when the
  /// pusher touches it (then `prefix` holds that point); `clearance` is its distance to the block.
  struct PathStart {
    Vec2 s;
    double clearance = 0.0;
    std::vector<Vec2> prefix;
  };

  // --- Act's steps.
  /// Starts finishing (retreat or hold) once coverage reaches the stop level; resumes planning when a
  /// held block's coverage drops below the resume level.
  void FinishOrResume(double coverage);
  /// Runs the current phase: its action, or nullopt when it handed over to the next phase.
  std::optional<Eigen::VectorXf> StepPhase(const View& v);
  std::optional<Eigen::VectorXf> StepPlan(const View& v);
  std::optional<Eigen::VectorXf> StepApproach(const View& v);
  std::optional<Eigen::VectorXf> StepPush(const View& v);
  std::optional<Eigen::VectorXf> StepRetreat(const View& v);
  Eigen::VectorXf Stay(const Robot& robot) const;
  void Next(Phase phase);

  // --- The model.
  /// Moves the pusher straight towards target_W (the whole step scaled down to max_delta_pos_m).
  Eigen::VectorXf Move(const Robot& robot, const Vec2& target_W) const;
  /// True when block-frame point q_B is in the robot's workspace (2 mm margin) at block pose X.
  bool InWorkspace(const Pose2& X, const Vec2& q_B) const;
  /// The weighted pose error (x_B, y_B, w * yaw) that the block still has to move.
  Eigen::Vector3d Error(const Pose2& X) const;
  /// Predicted weighted motion of the block per metre pushed at c along n (ellipsoidal limit surface).
  Eigen::Vector3d MotionPerMetre(const Vec2& c_B, const Vec2& n_B) const;
  /// The push length that minimizes the predicted remaining error (<= 0: pushing here does not help).
  double UsefulPush(const Pose2& X, const Candidate& k) const;
  /// The lever region of a contact, as an index into the modes: 0 the bar's left half, 1 its right
  /// half, 2 the stem.
  int Region(const Candidate& k) const;

  // --- The planner.
  /// Chooses the next push and its approach path (into push_ and path_B_); false when no push helps.
  bool Plan(const Pose2& X, const Vec2& p_W);
  /// Of the candidates (best predicted gain first, at most kPathCandidates), the one with the best gain
  /// per control step counting its path; nullptr when none has a path.
  Candidate* BestWithPath(const Pose2& X, const Vec2& start_B, std::vector<Candidate>* candidates) const;
  /// The candidate contacts on every edge with a positive predicted gain and a clear approach.
  std::vector<Candidate> Candidates(const Pose2& X, const Eigen::Vector3d& E, bool restrict_mode) const;
  /// Contact positions along edge a -> b (distances from a): evenly spaced, plus the point in line with
  /// the centroid.
  static std::vector<double> ContactPositions(const Vec2& a, const Vec2& b);
  /// The push at c_B along n_in on `edge` with its predicted gain; nullopt when it does not help (or,
  /// with restrict_mode, is a rotation push outside the mode's region).
  std::optional<Candidate> PredictPush(int edge, const Vec2& c_B, const Vec2& n_in, const Eigen::Vector3d& E,
                                       bool restrict_mode) const;
  /// Whether the pusher can come straight in along the normal touching only k's edge, from an approach
  /// point (set into k) clear of the block and in the workspace.
  bool ApproachIsClear(const Pose2& X, Candidate* k) const;
  /// Sets k's entry point: the first point back along the approach line well clear of the block.
  void FindEntry(const Pose2& X, Candidate* k) const;
  /// Shortest path (block frame) from `start` to k's approach point q_pre_B (through the graph of corner
  /// nodes and k's entry point) that keeps the pusher clear of the block; empty when there is none. The
  /// waypoints exclude the start; *length is the path's length.
  std::vector<Vec2> PlanPath(const Pose2& X, const Vec2& start, const Candidate& k, double* length) const;
  /// The path's start: steps straight away from the block first when the pusher touches it.
  PathStart LeaveContact(const Vec2& start) const;
  /// The graph's nodes: the start (0), k's approach point (1), k's entry point, the corner nodes in the
  /// workspace.
  std::vector<Vec2> GraphNodes(const Pose2& X, const Vec2& s, const Candidate& k) const;

  const PushT* task_;
  std::vector<Vec2> poly_;
  std::vector<Vec2> corner_nodes_B_;
  double pusher_radius_m_ = 0.0;
  double c_m_ = 0.0;
  double yaw_weight_m_ = 0.0;
  double stop_coverage_ = 1.0, resume_coverage_ = 1.0;
  Pose2 target_;
  double ws_min_[3], ws_max_[3];

  int mode_ = 0;
  Phase phase_ = Phase::kPlan;
  bool finishing_ = false;
  int phase_steps_ = 0;
  Candidate push_;
  std::vector<Vec2> path_B_;
  std::size_t waypoint_ = 0;
  double pushed_m_ = 0.0;
};

}  // namespace difftop
