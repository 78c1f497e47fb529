"""The command line as a user meets it: exit codes, messages, files, speed, no heavy imports."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, SPECS

CLI = [sys.executable, "-m", "snnspec.cli"]


def run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_validate_ok() -> None:
    r = run("validate", "specs/sma.yaml")
    assert r.returncode == 0, r.stderr
    assert "specs/sma.yaml: ok (network 'sma': 4 populations, 716 neurons" in r.stdout


def test_validate_library() -> None:
    r = run("validate", "specs/lib/std.yaml")
    assert r.returncode == 0 and "library:" in r.stdout


def test_validate_bad_exits_2_with_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "x.yaml"
    bad.write_text((SPECS / "sma.yaml").read_text().replace("rule: dual_eligibility", "rule: dual_eligibilty"))
    r = run("validate", str(bad))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr + r.stdout
    line = r.stderr.strip()
    assert line.endswith("network.projections[2].rule: unknown rule 'dual_eligibilty' (did you mean 'dual_eligibility'?)")
    assert line.startswith(f"{bad}:")


def test_empty_and_binary(tmp_path: Path) -> None:
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "bytes.yaml").write_bytes(b"snnspec: 1\nname: \xff\xfe\n")
    for name in ("empty.yaml", "bytes.yaml"):
        r = run("validate", str(tmp_path / name))
        assert r.returncode == 2 and "Traceback" not in r.stderr


def test_usage_error_exits_2() -> None:
    r = run("validate")
    assert r.returncode == 2


def test_compile_writes_ir(tmp_path: Path) -> None:
    # --png draws with Graphviz where it is installed and with matplotlib where it is not
    r = run("compile", "specs/sma.yaml", "-o", str(tmp_path / "sma"), "--png")
    assert r.returncode == 0, r.stderr
    for name in ("ir.json", "graph.dot", "graph.png", "summary.txt", "torch/sma.py"):
        assert (tmp_path / "sma" / name).stat().st_size > 0
    code = (tmp_path / "sma" / "torch" / "sma.py").read_text()
    compile(code, "sma.py", "exec")  # the generated module is valid Python
    assert "class Network(rt.Runtime):" in code and "def rule_dual_eligibility(" in code
    assert "MACs per step" in r.stdout
    data = json.loads((tmp_path / "sma" / "ir.json").read_text())
    assert data["graph"]["cost"]["plastic_synapses"] == 8192


def test_compile_without_graphviz_says_why_no_png(tmp_path: Path) -> None:
    if shutil.which("dot"):
        pytest.skip("graphviz is installed: the default draws graph.png")
    r = run("compile", "specs/sma.yaml", "-o", str(tmp_path / "sma"))
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "sma" / "graph.png").exists()
    assert "graph.png not drawn" in r.stdout + r.stderr


def test_compile_library_is_an_error(tmp_path: Path) -> None:
    r = run("compile", "specs/lib/neurons.yaml", "-o", str(tmp_path))
    assert r.returncode == 2 and "defines no 'network'" in r.stderr


@pytest.mark.parametrize("command", ["compile", "run"])
def test_experiment_spec_to_compile_or_run_names_its_network_specs(command: str, tmp_path: Path) -> None:
    r = run(command, "specs/sma_quadruped.yaml", "-o", str(tmp_path / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"is an experiment spec (kind: experiment), and '{command}' takes a network spec" in r.stderr
    assert "specs/sma_nonplastic.yaml" in r.stderr and "snnspec train specs/sma_quadruped.yaml" in r.stderr
    assert not (tmp_path / "out").exists()


def test_compile_to_a_file_is_an_error(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    r = run("compile", "specs/sma.yaml", "-o", str(f))
    assert r.returncode == 2 and "not a folder" in r.stderr and f.read_text() == "x"


def test_schema_is_json_schema() -> None:
    r = run("schema")
    assert r.returncode == 0
    schema = json.loads(r.stdout)
    refs = {branch["$ref"].rsplit("/", 1)[-1] for branch in schema["anyOf"]}
    assert refs == {"SpecFile", "ExperimentFile"}  # network/library specs and experiment specs
    assert "network" in schema["$defs"]["SpecFile"]["properties"]
    assert "from" in schema["$defs"]["Projection"]["properties"]
    experiment = schema["$defs"]["ExperimentFile"]["properties"]
    assert {"phases", "env", "profiles", "policy"} <= set(experiment)
    assert "lin_vel_x" in schema["$defs"]["CommandSection"]["properties"]  # the env section, from EnvConfig


def test_help_answers() -> None:
    r = run("--help")
    assert r.returncode == 0
    for word in ("validate", "compile", "run", "train", "schema"):
        assert word in r.stdout


def test_no_torch_or_mujoco_and_fast() -> None:
    """validate and compile (code generation included) import neither torch nor mujoco; a cold process stays
    well under the budget."""
    code = (
        "import sys, time; t=time.perf_counter(); from snnspec.cli import app; "
        "from snnspec.ir.build import build_ir; from snnspec.api import generate_code; "
        "generate_code(build_ir('specs/sma.yaml'), 'torch'); "
        "assert 'torch' not in sys.modules and 'mujoco' not in sys.modules, sorted(m for m in sys.modules if m in ('torch','mujoco')); "
        "print(time.perf_counter()-t)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    t0 = time.perf_counter()
    r = run("validate", "specs/sma.yaml")
    wall = time.perf_counter() - t0
    assert r.returncode == 0
    assert wall < 5.0  # the 1 s goal is measured by benchmarks/cli_startup.py; this guards against regressions
