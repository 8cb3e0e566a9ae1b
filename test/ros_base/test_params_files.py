"""Parameters files read as a person wrote them (irldc_ros_base.params_files): not YAML, or a key the node
does not have, is one line naming the file and the key, exit 2; the shipped configs pass."""

import subprocess
from pathlib import Path

import pytest

from irldc_ros_base import params_files
from irldc_ros_base.params_files import ParamsFileError

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "src").glob("*/config/*.yaml"))


class FakeNode:
    def __init__(self, name, namespace, declared):
        self.name, self.namespace, self._parameters = name, namespace, dict.fromkeys(declared)

    def get_name(self):
        return self.name

    def get_namespace(self):
        return self.namespace


def write(tmp_path, text):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    return str(path)


def test_a_misspelled_key_for_this_node_is_refused_with_the_near_name(tmp_path):
    path = write(tmp_path, "/**/reward_estimator:\n  ros__parameters:\n    bacth: 5\n")
    with pytest.raises(ParamsFileError, match=r"reward_estimator has no parameter 'bacth' \(did you mean 'batch'\?\)"):
        params_files.check_node(FakeNode("reward_estimator", "/", ["batch", "beta"]), [path])


def test_keys_for_other_nodes_or_for_every_node_are_not_this_nodes_to_check(tmp_path):
    path = write(tmp_path, "/**/learner:\n  ros__parameters: {critique_window: 1.0}\n"
                           "/**:\n  ros__parameters: {use_sim_time: true, some_other_nodes_key: 1}\n")
    params_files.check_node(FakeNode("reward_estimator", "/", ["batch", "use_sim_time"]), [path])


@pytest.mark.parametrize("section,name,namespace,names", [
    ("learner", "learner", "/", True), ("/**/learner", "learner", "/robot1", True),
    ("/robot1/learner", "learner", "/robot1", True), ("/robot2/learner", "learner", "/robot1", False),
    ("/**", "learner", "/", False), ("/**/teleop_key", "learner", "/", False)])
def test_which_sections_name_a_node(section, name, namespace, names):
    assert params_files.names_node(section, name, namespace) is names


@pytest.mark.parametrize("text,problem", [("{not: yaml: [", "not YAML"), ("just text", "not a parameters file"),
                                          ("learner:\n  batch: 5\n", "not a parameters file")])
def test_a_file_that_is_not_parameters_yaml_is_one_clear_error(tmp_path, text, problem):
    with pytest.raises(ParamsFileError, match=problem):
        params_files.load(write(tmp_path, text))


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
def test_the_shipped_configs_are_parameters_files(config):
    assert params_files.load(config)


def test_a_node_given_a_misspelled_key_exits_2_with_one_line(tmp_path, ros_domain):
    from graph_helpers import exe, ros_args
    path = write(tmp_path, "/**/learner:\n  ros__parameters:\n    critique_windw: 5.0\n")
    result = subprocess.run([exe("learner")] + ros_args(params_files=(path,)), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stderr
    lines = [x for x in result.stderr.splitlines() if x.strip() and not x.startswith("[INFO]")]
    assert lines == [f"learner: --params-file {path}: /**/learner: learner has no parameter 'critique_windw' "
                     "(did you mean 'critique_window'?)"], result.stderr
    bad = write(tmp_path, "{not: yaml: [")
    result = subprocess.run([exe("learner")] + ros_args(params_files=(bad,)), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "not YAML" in result.stderr


def test_the_command_line_parameters_for_this_node_are_read_as_rcl_reads_them():
    argv = ["learner", "--ros-args", "-p", "a:=1", "-p", "learner:b:=2", "-p", "other:c:=3", "--param", "d:=x",
            "-r", "e:=f", "-p", "a:=2"]
    assert params_files.command_line_parameters(argv, "learner") == ["a", "b", "d", "a"]
    node = FakeNode("learner", "/", ["critique_window", "a", "use_sim_time"])
    assert params_files.unknown_command_line_parameters(node, ["--ros-args", "-p", "critique_windw:=5.0", "-p", "a:=1",
                                                               "-p", "zzz:=1"]) == \
        [("critique_windw", "critique_window"), ("zzz", None)]


def test_a_node_given_an_unknown_p_says_so_in_one_line_and_runs_on(ros_domain):
    import signal
    import time

    from graph_helpers import exe, ros_args
    proc = subprocess.Popen([exe("learner")] + ros_args() + ["-p", "critique_windw:=5.0"], stderr=subprocess.PIPE,
                            text=True)
    try:
        end, seen = time.monotonic() + 60, ""
        while time.monotonic() < end and "no such parameter" not in seen:
            seen += proc.stderr.readline()
        assert ("-p critique_windw: learner has no such parameter; ignored (did you mean 'critique_window'?)"
                in seen), seen
        assert proc.poll() is None                       # it runs on, on the default
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
