"""Goal curricula: pure, jittable goal proposers (thesis 3.4-3.5, A.3)."""

from mjx_scales.curricula.base import Curriculum
from mjx_scales.curricula.base import CurriculumState
from mjx_scales.curricula.base import Feedback
from mjx_scales.curricula.base import NO_POLICY
from mjx_scales.curricula.base import PolicyView
from mjx_scales.curricula.goal_gan import GoalGanState
from mjx_scales.curricula.goal_gan import make_goal_gan
from mjx_scales.curricula.goal_gan import REPLAY_FILTERS
from mjx_scales.curricula.goal_replay import GoalReplayState
from mjx_scales.curricula.labels import difficulty_metrics
from mjx_scales.curricula.labels import goid_labels
from mjx_scales.curricula.labels import learning_progress_labels
from mjx_scales.curricula.lsgan import GanConfig
from mjx_scales.curricula.lsgan import GanState
from mjx_scales.curricula.sagg_riac import SaggRiacState
from mjx_scales.curricula.sagg_riac import make_sagg_riac
from mjx_scales.curricula.self_play import alice_reward
from mjx_scales.curricula.self_play import bob_reward
from mjx_scales.curricula.self_play import bob_time
from mjx_scales.curricula.simple import box_sampler
from mjx_scales.curricula.simple import make_rejection_oracle
from mjx_scales.curricula.simple import make_uniform

__all__ = [
    'Curriculum',
    'CurriculumState',
    'Feedback',
    'NO_POLICY',
    'PolicyView',
    'GoalGanState',
    'make_goal_gan',
    'REPLAY_FILTERS',
    'GoalReplayState',
    'difficulty_metrics',
    'goid_labels',
    'learning_progress_labels',
    'GanConfig',
    'GanState',
    'SaggRiacState',
    'make_sagg_riac',
    'alice_reward',
    'bob_reward',
    'bob_time',
    'box_sampler',
    'make_rejection_oracle',
    'make_uniform',
]
