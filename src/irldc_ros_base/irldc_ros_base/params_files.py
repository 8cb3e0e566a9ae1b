"""Parameters files (``--ros-args --params-file FILE``) read as a person wrote them: checked before rclpy
reads them, and every key a section naming this node sets must be one of its parameters.

rcl refuses a file that is not parameters YAML with two lines of its own and the node then exits 1;
a misspelled key (``bacth: 5``) it takes silently, and the node runs on its default. Here either is one
line naming the file and the key, and exit 2 (:class:`ParamsFileError`, a configuration error). A
section for every node (``/**``) may hold keys other nodes declare: those are not checked.
"""

from __future__ import annotations

import difflib

import yaml

from irldc_core.failures import ConfigError


class ParamsFileError(ConfigError):
    """A parameters file that is not one, or sets a parameter this node does not have."""


def files_in(args):
    """The ``--params-file`` paths of a command line's ``--ros-args`` sections."""
    out, args = [], list(args or [])
    for i, a in enumerate(args[:-1]):
        if a == "--params-file":
            out.append(args[i + 1])
    return out


def command_line_parameters(args, name):
    """The names ``-p``/``--param`` sets in a command line's ``--ros-args`` sections for the node ``name``
    (``name:=value``, or ``NODE:name:=value`` when NODE is ``name``)."""
    out, args = [], list(args or [])
    for i, a in enumerate(args[:-1]):
        if a in ("-p", "--param") and ":=" in args[i + 1]:
            key = args[i + 1].split(":=", 1)[0]
            node, _, key = key.rpartition(":")
            if node in ("", name):
                out.append(key)
    return out


def unknown_command_line_parameters(node, args):
    """The ``-p`` names this node does not declare, each with its nearest declared name (or None): rclpy
    ignores them silently (a ``-p bacth:=5`` runs on the default), so the node says so in one line."""
    declared = sorted(node._parameters)
    return [(key, (difflib.get_close_matches(key, declared, n=1) or [None])[0])
            for key in dict.fromkeys(command_line_parameters(args, node.get_name())) if key not in node._parameters]


def load(path):
    """``{section: {parameter: value}}`` of a parameters file (nested names joined with '.')."""
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ParamsFileError(f"--params-file {path}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ParamsFileError(f"--params-file {path}: not YAML{where}: {getattr(exc, 'problem', None) or exc}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)
                                             for v in data.values()):
        raise ParamsFileError(f"--params-file {path}: not a parameters file: expected 'NODE: {{ros__parameters: "
                              f"{{name: value, ...}}}}' sections")
    return {str(section): dict(_flat(body["ros__parameters"])) for section, body in data.items()}


def _flat(params, prefix=""):
    for key, value in params.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def names_node(section, name, namespace):
    """Whether a section names this node itself (``learner``, ``/**/learner``, ``/robot1/learner``), not
    every node (``/**``)."""
    parts = [p for p in section.strip("/").split("/") if p]
    if not parts or parts[-1] != name:
        return False
    path = [p for p in namespace.strip("/").split("/") if p]
    wanted = parts[:-1]
    return wanted in ([], ["**"]) or wanted == path or (wanted[:1] == ["**"] and path[-len(wanted) + 1:] == wanted[1:])


def check_node(node, files):
    """Refuse a key that a section naming ``node`` sets and ``node`` does not declare."""
    declared = set(node._parameters)          # rclpy's declared parameters, use_sim_time included
    for path in files:
        for section, params in load(path).items():
            if not names_node(section, node.get_name(), node.get_namespace()):
                continue
            for key in params:
                if key not in declared:
                    near = difflib.get_close_matches(key, sorted(declared), n=1)
                    raise ParamsFileError(f"--params-file {path}: {section}: {node.get_name()} has no parameter "
                                          f"{key!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
