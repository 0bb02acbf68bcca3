"""MJX task environments and their registry."""

# First, so that MJX's notice about its optional Warp backend is not printed.
from envs import mjx_import  # noqa: F401  # pylint: disable=unused-import

from envs.base import EnvConfig, MjxTaskEnv, State, Task
from envs.registry import ALL_ENVS, get_config, make

__all__ = ['ALL_ENVS', 'EnvConfig', 'MjxTaskEnv', 'State', 'Task',
           'get_config', 'make']
