"""Joint and Cartesian trajectories for the ED-7220C (paper ch. 3), planned on the host.

One module per job (docs/kinematics.md, "Trajectories"):

* `profiles`: single segments per joint — `cubic`, `quintic`, `lspb` — `min_duration`,
  and the piecewise `Trajectory`;
* `joint_path`: rest-to-rest paths through waypoints inside per-joint limits;
* `cartesian`: straight tool lines, followed by continuity and refused before anything moves
  for the problems of §3.2 (unreachable points, joint rates near singularities, a change of
  IK branch) and for collisions;
* `points_file`: the .csv / .toml waypoint files of `edarm traj`;
* `sampling`: what gets streamed (`sample_plan`, checked on the setpoints themselves),
  planning a file from where the arm is.

Every refusal is a `TrajectoryError` (a UsageError: exit code 2, nothing was sent) with a
one-line reason.
"""

from .cartesian import MAX_LINE_S, CartesianPlan, cartesian_line  # noqa: F401
from .errors import (  # noqa: F401  (re-exported)
    BranchError,
    CollisionError,
    JointRateError,
    LspbInfeasible,
    PathError,
    TrajectoryError,
    WorkspaceError,
)
from .joint_path import joint_path  # noqa: F401
from .points_file import CARTESIAN_COLUMNS, EXTRA_JOINTS, TIME_COLUMNS, PointsFile, read_points_file  # noqa: F401
from .profiles import (  # noqa: F401  (re-exported)
    PROFILES,
    LspbSegment,
    PolySegment,
    Segment,
    Trajectory,
    cubic,
    lspb,
    min_duration,
    quintic,
    scalar_profile,
)
from .sampling import (  # noqa: F401  (re-exported)
    SampledPlan,
    check_clear,
    concatenate,
    limits_for,
    plan_points_file,
    rate_limits_deg,
    sample_plan,
    setpoint_rates,
)
