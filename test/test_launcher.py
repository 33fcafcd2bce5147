"""vbi_ros.nodes.launcher.run_node when a node's ``__init__`` fails: the exit status and
the one error line, and the node it had built destroyed before the context is shut down
(not left to the garbage collector at interpreter exit, after the shutdown)."""
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros

#: a node that fails after Node.__init__ (as the player does on a truncated bag, and every
#: node on a bad parameter); the order of destroy_node and try_shutdown is printed
SCRIPT = """
import sys
import rclpy
from rclpy.node import Node
from vbi_ros.nodes import launcher
from vbi_ros.params import ParameterError

events = []
real_shutdown = rclpy.try_shutdown
rclpy.try_shutdown = lambda *a, **k: (events.append("shutdown"), real_shutdown(*a, **k))[1]


class Failing(Node):
    NAME = "failing"

    def __init__(self):
        super().__init__(self.NAME)
        if sys.argv[1] == "parameter":
            raise ParameterError("bag", "", "a bag", "no bag given")
        raise launcher.NodeFailure("the bag is truncated")

    def destroy_node(self):
        events.append("destroy")
        return super().destroy_node()

    def run(self, executor):
        raise AssertionError("not reached")


code = launcher.run_node(Failing)
print(" ".join(events))
sys.exit(code)
"""


@pytest.mark.parametrize("failure, status, line", [("node", 1, "failing: error: the bag is truncated"),
                                                    ("parameter", 2, "invalid parameter: ")])
def test_a_node_failing_in_init_is_destroyed_before_the_shutdown(env, failure, status, line):
    proc = subprocess.run([sys.executable, "-c", SCRIPT, failure], env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == status, proc.stderr
    assert line in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout.split() == ["destroy", "shutdown"], (proc.stdout, proc.stderr)
