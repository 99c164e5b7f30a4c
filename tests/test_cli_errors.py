"""Every command refuses bad input with one line on stderr and changes nothing.

One table (:data:`CASES`) of bad inputs, one case each, run through ``edgecut.cli.app``:
the command must exit non-zero with exactly one line ``edgecut: error: ...`` on stderr
naming the culprit (the path or the flag), print nothing on stdout, show no traceback, and
leave every file and folder under the test's paths as it was. docs/errors.md lists the
cases by id. A couple of real processes, Ctrl-C and the good inputs are tested after it.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from edgecut.cli import app

RUNNER = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
Setup = Callable[[Path, Path], None]
"""Makes a case's inputs: ``setup(tmp, shared)`` (``tmp``: the case's own folder)."""


# --------------------------------------------------------------------------------------
# Shared inputs: a tiny reproduce run (its stores, classifier and results), a demo, a DMP
# and a bag. Each case may read them; the test checks that none changes.
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from edgecut.protocol import ProtocolSizes, reproduce

    root = tmp_path_factory.mktemp("shared")
    sizes = ProtocolSizes(nominal=1, dataset=12, n_test=3, n_folds=3, closed_loop=1)
    reproduce(out=root / "rep", sizes=sizes, improved="none", progress=False)
    for args in (
        ["demo", "--out", str(root / "demo.csv")],
        ["fit-dmp", str(root / "demo.csv"), "--out", str(root / "dmp.json")],
        ["export", str(root / "rep" / "store" / "nominal"), str(root / "bag.mcap")],
    ):
        result = RUNNER.invoke(app, args)
        assert result.exit_code == 0, result.output
    return root


def _snapshot(root: Path) -> dict[str, tuple[object, ...]]:
    """Every path under ``root``: folders with their mtime, files with size, mtime, hash."""
    out: dict[str, tuple[object, ...]] = {}
    for path in sorted(root.rglob("*")):
        st = path.lstat()
        key = str(path.relative_to(root))
        if stat.S_ISDIR(st.st_mode):
            out[key] = ("dir", st.st_mtime_ns)
        else:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            out[key] = ("file", st.st_size, st.st_mtime_ns, digest)
    return out


# --------------------------------------------------------------------------------------
# Setups
# --------------------------------------------------------------------------------------


def _write(name: str, data: str | bytes) -> Setup:
    def setup(tmp: Path, shared: Path) -> None:
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)

    return setup


def _mkdir(name: str) -> Setup:
    return lambda tmp, shared: (tmp / name).mkdir(parents=True)


def _copy(src: str, name: str) -> Setup:
    """Copy ``shared / src`` (a file or a folder) to ``tmp / name``."""

    def setup(tmp: Path, shared: Path) -> None:
        source = shared / src
        if source.is_dir():
            shutil.copytree(source, tmp / name)
        else:
            shutil.copy2(source, tmp / name)

    return setup


def _truncate_trial(store: str, index: int = 1, keep: int = 2000) -> Setup:
    """A trial file of ``tmp / store`` cut to its first ``keep`` bytes."""

    def setup(tmp: Path, shared: Path) -> None:
        path = tmp / store / "data" / "chunk-000" / f"episode_{index:06d}.parquet"
        path.write_bytes(path.read_bytes()[:keep])

    return setup


def _truncate(name: str, keep: int) -> Setup:
    def setup(tmp: Path, shared: Path) -> None:
        path = tmp / name
        path.write_bytes(path.read_bytes()[:keep])

    return setup


def _edit_json(name: str, edit: Callable[[dict], object]) -> Setup:
    """``tmp / name`` rewritten after ``edit`` changed its object in place."""

    def setup(tmp: Path, shared: Path) -> None:
        path = tmp / name
        data = json.loads(path.read_text())
        edit(data)
        path.write_text(json.dumps(data))

    return setup


def _empty_store(name: str) -> Setup:
    def setup(tmp: Path, shared: Path) -> None:
        from edgecut.store import TrialStore

        TrialStore(tmp / name)

    return setup


def _all(*setups: Setup) -> Setup:
    def setup(tmp: Path, shared: Path) -> None:
        for s in setups:
            s(tmp, shared)

    return setup


def _none(tmp: Path, shared: Path) -> None:
    pass


def _shipped(name: str) -> Path:
    from edgecut.config import config_dir

    return config_dir() / name


def _edit_shipped(src: str, name: str, *edits: tuple[str, str]) -> Setup:
    """``tmp / name``: the shipped ``configs/src`` with each ``(old, new)`` text replaced."""

    def setup(tmp: Path, shared: Path) -> None:
        text = _shipped(src).read_text(encoding="utf-8")
        for old, new in edits:
            assert old in text, old
            text = text.replace(old, new, 1)
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_text(text, encoding="utf-8")

    return setup


def _priors(*edits: tuple[str, str]) -> Setup:
    return _edit_shipped("priors/paper.toml", "p.toml", *edits)


def _targets(*edits: tuple[str, str]) -> Setup:
    return _edit_shipped("targets/paper.toml", "t.toml", *edits)


PULP_PATH = 'path = "tissue.pulp.toughness.median"'


@dataclass(frozen=True)
class Case:
    """One bad input.

    Attributes:
        id: The case's id (docs/errors.md's "test" column).
        args: The command line; ``{tmp}`` is the case's folder, ``{shared}`` the shared one,
            ``{store}`` a 12-trial store, ``{clf}`` a classifier, ``{dmp}`` a DMP JSON,
            ``{demo}`` a demonstration CSV, ``{bag}`` a one-trial MCAP bag, ``{port}`` a
            closed TCP port.
        culprit: Text the error line must contain (the same placeholders).
        setup: Makes the case's own inputs in ``{tmp}``.
        usage: A usage error of typer's own (exit 2, a usage block naming the flag).
        read_only: A folder under ``{tmp}`` made read-only (skipped where that has no
            effect, as for root).
        scheduler_timeout: Dask's connect timeout for the case.
    """

    id: str
    args: tuple[str, ...]
    culprit: str
    setup: Setup = _none
    usage: bool = False
    read_only: str | None = None
    scheduler_timeout: str | None = field(default=None)


def case(id: str, args: str, culprit: str, setup: Setup = _none, **kw: object) -> Case:
    return Case(id, tuple(args.split()), culprit, setup, **kw)  # type: ignore[arg-type]


def _robot(*edits: tuple[str, str]) -> Setup:
    """``r.toml``: configs/robots/sim.toml with each ``(old, new)`` replaced."""
    text = (Path(__file__).resolve().parents[1] / "configs" / "robots" / "sim.toml").read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    return _write("r.toml", text)


TICKS = "max_bad_ticks = 5"
NOT_TOML = _write("bad.toml", "this is = not [toml\n")
UNKNOWN_KEY_TOML = _write("typo.toml", 'extends = "paper.toml"\nradius_typo = 3\n')
BAD_CONTROLLER_TOML = _write("ctl.toml", 'extends = "paper.toml"\n[control]\ncontroller = "x"\n')
AFILE = _write("afile", "not a folder\n")
ADIR = _mkdir("adir")
JUNK = _write("junk/notes.txt", "not a store\n")
CLF = _copy("rep/classifier.json", "clf.json")
REP = _copy("rep", "rep")
STORE = _copy("rep/store/dataset", "store")
HEADER = "t,x,y,z,qw,qx,qy,qz\n"
WORLD_TOML = _write("w.toml", 'extends = "paper.toml"\n')

CASES = [
    # ---------------------------------------------------------------- demo
    case("demo-out-is-a-folder", "demo --out {tmp}/adir", "{tmp}/adir", ADIR),
    case("demo-out-parent-is-a-file", "demo --out {tmp}/afile/demo.csv", "{tmp}/afile", AFILE),
    case("demo-out-folder-missing", "demo --out {tmp}/nodir/demo.csv", "{tmp}/nodir"),
    case("demo-config-missing", "demo --config {tmp}/missing.toml", "{tmp}/missing.toml"),
    case("demo-config-not-toml", "demo --config {tmp}/bad.toml", "{tmp}/bad.toml", NOT_TOML),
    case("demo-config-is-a-folder", "demo --config {tmp}/adir", "{tmp}/adir", ADIR),
    case("demo-seed-negative", "demo --seed -1", "--seed", usage=True),
    case(
        "demo-out-read-only-folder",
        "demo --out {tmp}/ro/demo.csv",
        "{tmp}/ro",
        _mkdir("ro"),
        read_only="ro",
    ),
    # ---------------------------------------------------------------- fit-dmp
    case("fit-dmp-csv-missing", "fit-dmp {tmp}/missing.csv", "{tmp}/missing.csv"),
    case("fit-dmp-csv-empty", "fit-dmp {tmp}/e.csv", "{tmp}/e.csv", _write("e.csv", "")),
    case("fit-dmp-csv-is-a-folder", "fit-dmp {tmp}/adir", "{tmp}/adir", ADIR),
    case(
        "fit-dmp-csv-wrong-columns",
        "fit-dmp {tmp}/w.csv",
        "{tmp}/w.csv",
        _write("w.csv", "a,b\n1,2\n"),
    ),
    case(
        "fit-dmp-csv-not-numbers",
        "fit-dmp {tmp}/n.csv",
        "{tmp}/n.csv",
        _write("n.csv", HEADER + "0,1,2,3,1,0,0,0\nfoo,1,2,3,1,0,0,0\n"),
    ),
    case(
        "fit-dmp-csv-not-utf8",
        "fit-dmp {tmp}/b.csv",
        "{tmp}/b.csv",
        _write("b.csv", b"\xff\xfe\x00t,x\n"),
    ),
    case("fit-dmp-out-is-a-folder", "fit-dmp {demo} --out {tmp}/adir", "{tmp}/adir", ADIR),
    # ---------------------------------------------------------------- collect
    case("collect-out-is-a-file", "collect --trials 1 --out {tmp}/afile", "{tmp}/afile", AFILE),
    case(
        "collect-out-parent-is-a-file",
        "collect --trials 1 --out {tmp}/afile/store",
        "{tmp}/afile",
        AFILE,
    ),
    case("collect-out-not-a-store", "collect --trials 1 --out {tmp}/junk", "{tmp}/junk", JUNK),
    case(
        "collect-store-full-without-resume",
        "collect --trials 3 --out {store}",
        "--resume",
    ),
    case(
        "collect-store-of-another-campaign",
        "collect --trials 3 --seed 5 --resume --out {store}",
        "{store}",
    ),
    case(
        "collect-dmp-missing",
        "collect --trials 1 --out {tmp}/s --dmp {tmp}/missing.json",
        "{tmp}/missing.json",
    ),
    case(
        "collect-dmp-truncated",
        "collect --trials 1 --out {tmp}/s --dmp {tmp}/dmp.json",
        "{tmp}/dmp.json",
        _all(_copy("dmp.json", "dmp.json"), _truncate("dmp.json", 40)),
    ),
    case(
        "collect-dmp-is-a-classifier",
        "collect --trials 1 --out {tmp}/s --dmp {tmp}/clf.json",
        "{tmp}/clf.json",
        CLF,
    ),
    case(
        "collect-config-unknown-key",
        "collect --trials 1 --out {tmp}/s --config {tmp}/typo.toml",
        "radius_typo",
        UNKNOWN_KEY_TOML,
    ),
    case(
        "collect-config-unknown-controller",
        "collect --trials 1 --out {tmp}/s --config {tmp}/ctl.toml",
        "{tmp}/ctl.toml",
        BAD_CONTROLLER_TOML,
    ),
    case("collect-trials-zero", "collect --trials 0 --out {tmp}/s", "--trials", usage=True),
    case("collect-workers-zero", "collect --workers 0 --out {tmp}/s", "--workers", usage=True),
    case("collect-seed-negative", "collect --seed -1 --out {tmp}/s", "--seed", usage=True),
    case(
        "collect-segments-per-fruit-zero",
        "collect --segments-per-fruit 0 --out {tmp}/s",
        "--segments-per-fruit must be in 1..12 (the scenario's fruit has 12 segments); got 0",
    ),
    case(
        "collect-segments-per-fruit-too-many",
        "collect --segments-per-fruit 13 --out {tmp}/s",
        "--segments-per-fruit must be in 1..12",
    ),
    case(
        "collect-config-segments-per-fruit-too-many",
        "collect --config {tmp}/k.toml --out {tmp}/s",
        "{tmp}/k.toml",
        _write("k.toml", 'extends = "paper.toml"\n[fruit]\nsegments_per_fruit = 13\n'),
    ),
    case(
        "collect-out-read-only-folder",
        "collect --trials 1 --out {tmp}/ro/store",
        "{tmp}/ro",
        _mkdir("ro"),
        read_only="ro",
    ),
    # ---------------------------------------------------------------- train
    case("train-store-mistyped", "train {tmp}/stroe", "{tmp}/stroe"),
    case("train-store-is-a-file", "train {tmp}/afile", "{tmp}/afile", AFILE),
    case("train-store-empty-folder", "train {tmp}/adir", "{tmp}/adir", ADIR),
    case("train-store-not-a-store", "train {tmp}/junk", "{tmp}/junk", JUNK),
    case("train-store-without-trials", "train {tmp}/e", "{tmp}/e", _empty_store("e")),
    case(
        "train-store-truncated-trial",
        "train {tmp}/store --out {tmp}/c.json",
        "episode_000001.parquet",
        _all(STORE, _truncate_trial("store")),
    ),
    case(
        "train-store-bad-metadata",
        "train {tmp}/store --out {tmp}/c.json",
        "edgecut.json",
        _all(STORE, _write("store/meta/edgecut.json", "{")),
    ),
    case("train-feature-map-unknown", "train {store} --feature-map foo", "--feature-map"),
    case("train-C-zero", "train {store} --C 0", "--C"),
    case("train-C-not-a-number", "train {store} --C nan", "--C"),
    case("train-out-is-a-folder", "train {store} --out {tmp}/adir", "{tmp}/adir", ADIR),
    case(
        "train-out-parent-is-a-file",
        "train {store} --out {tmp}/afile/c.json",
        "{tmp}/afile",
        AFILE,
    ),
    # ---------------------------------------------------------------- evaluate
    case("evaluate-store-mistyped", "evaluate {tmp}/stroe", "{tmp}/stroe"),
    case("evaluate-store-without-trials", "evaluate {tmp}/e", "{tmp}/e", _empty_store("e")),
    case(
        "evaluate-store-truncated-trial",
        "evaluate {tmp}/store",
        "episode_000001.parquet",
        _all(STORE, _truncate_trial("store")),
    ),
    case("evaluate-feature-map-unknown", "evaluate {store} --feature-map foo", "--feature-map"),
    case("evaluate-folds-one", "evaluate {store} --folds 1", "--folds", usage=True),
    case("evaluate-n-test-zero", "evaluate {store} --n-test 0", "--n-test", usage=True),
    case("evaluate-too-few-trials", "evaluate {store} --folds 12", "{store}"),
    # ---------------------------------------------------------------- the robot file
    case(
        "run-robot-unknown-key",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': unknown key 'safety.max_age'",
        _robot((TICKS, TICKS + "\nmax_age = 1")),
    ),
    case(
        "run-robot-missing-transport",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': missing key 'transport'",
        _write("r.toml", "[control]\nrate = 100.0\n"),
    ),
    case(
        "run-robot-string-for-a-number",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'control.rate': Input should be a valid number; got '100'",
        _robot(("rate = 100.0", 'rate = "100"')),
    ),
    case(
        "run-robot-float-for-an-integer",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'safety.max_bad_ticks': Input should be a valid integer; got 2.5",
        _robot((TICKS, "max_bad_ticks = 2.5")),
    ),
    case(
        "run-robot-domain-out-of-range",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "'transport.domain_id': Input should be less than or equal to 232; got 300",
        _robot(("domain_id = 0", "domain_id = 300")),
    ),
    case(
        "run-robot-nan",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "'safety.max_state_age': Input should be a finite number; got nan",
        _robot(("max_state_age = 0.015", "max_state_age = nan")),
    ),
    case(
        "run-robot-endpoint-without-protocol",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "'transport.connect': each endpoint must be PROTO/HOST:PORT",
        _robot(('"tcp/127.0.0.1:7448"', '"localhost:7448"')),
    ),
    case(
        "run-robot-topic-not-absolute",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "'topics.command': must be an absolute ROS 2 name",
        _robot(('command = "/forward_position_controller/commands"', 'command = "cmd"')),
    ),
    case(
        "run-robot-urdf-keys-with-the-pr2",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'arm.tool_link' only with model = 'urdf'",
        _robot(('model = "pr2"', 'model = "pr2"\ntool_link = "tool0"')),
    ),
    case(
        "run-robot-urdf-without-its-file",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'arm.urdf' and 'arm.tool_link' must be given with model = 'urdf'",
        _robot(('model = "pr2"', 'model = "urdf"')),
    ),
    case(
        "run-robot-lower-above-upper",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'safety.lower' must be <= 'safety.upper' for every joint; not at joint(s) [1]",
        _robot((TICKS, TICKS + "\nlower = [0.0, 1.0]\nupper = [1.0, 0.5]")),
    ),
    case(
        "run-robot-two-errors-both-named",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "'control.rate': Input should be greater than 0; got -1.0; 'control.time': Input should "
        "be 'wall' or 'stepped'; got 'fast'",
        _robot(("rate = 100.0", "rate = -1.0"), ('time = "stepped"', 'time = "fast"')),
    ),
    case(
        "run-robot-limits-not-one-per-joint",
        "run --robot {tmp}/r.toml --dmp {dmp}",
        "r.toml': 'safety.lower' must have 7 values, one per joint of the arm; got 2",
        _robot((TICKS, TICKS + "\nlower = [0.0, 0.0]\nupper = [1.0, 1.0]")),
    ),
    case(
        "collect-robot-float-for-an-integer",
        "collect --robot {tmp}/r.toml --dmp {dmp} --trials 1 --out {tmp}/store",
        "r.toml': 'safety.max_bad_ticks': Input should be a valid integer; got 2.5",
        _robot((TICKS, "max_bad_ticks = 2.5")),
    ),
    case(
        "reproduce-robot-unknown-key",
        "reproduce --robot {tmp}/r.toml --out {tmp}/out",
        "r.toml': unknown key 'safety.max_age'",
        _robot((TICKS, TICKS + "\nmax_age = 1")),
    ),
    case(
        "serve-sim-robot-unknown-key",
        "serve-sim --robot {tmp}/r.toml",
        "r.toml': unknown key 'safety.max_age'",
        _robot((TICKS, TICKS + "\nmax_age = 1")),
    ),
    case(
        "serve-sim-fault-not-kind-at-tick",
        "serve-sim --robot {tmp}/r.toml --fault lag@3",
        "--fault must be KIND@TICK or delay@TICK:LAG",
        _robot(),
    ),
    # ---------------------------------------------------------------- run
    case("run-render-wrong-suffix", "run --render {tmp}/trial.mp4", "--render"),
    case(
        "run-render-folder-missing", "run --render {tmp}/nodir/trial.gif", "{tmp}/nodir/trial.gif"
    ),
    case("run-controller-without-classifier", "run --controller servo", "--classifier"),
    case("run-controller-unknown", "run --classifier {clf} --controller sevro", "--controller"),
    case("run-mode-unknown", "run --mode fast", "--mode"),
    case("run-classifier-missing", "run --classifier {tmp}/missing.json", "{tmp}/missing.json"),
    case(
        "run-classifier-empty",
        "run --classifier {tmp}/e.json",
        "{tmp}/e.json",
        _write("e.json", ""),
    ),
    case(
        "run-classifier-truncated",
        "run --classifier {tmp}/clf.json",
        "{tmp}/clf.json",
        _all(CLF, _truncate("clf.json", 300)),
    ),
    case(
        "run-classifier-missing-key",
        "run --classifier {tmp}/clf.json",
        "{tmp}/clf.json",
        _all(CLF, _edit_json("clf.json", lambda d: d.pop("coef"))),
    ),
    case(
        "run-classifier-is-a-dmp",
        "run --classifier {tmp}/dmp.json",
        "{tmp}/dmp.json",
        _copy("dmp.json", "dmp.json"),
    ),
    case(
        "run-classifier-json-list",
        "run --classifier {tmp}/l.json",
        "{tmp}/l.json",
        _write("l.json", "[1, 2]"),
    ),
    case("run-dmp-is-a-folder", "run --dmp {tmp}/adir", "{tmp}/adir", ADIR),
    case(
        "run-dmp-missing-key",
        "run --dmp {tmp}/dmp.json",
        "{tmp}/dmp.json",
        _all(_copy("dmp.json", "dmp.json"), _edit_json("dmp.json", lambda d: d.pop("state"))),
    ),
    case(
        "run-config-not-utf8",
        "run --config {tmp}/b.toml",
        "{tmp}/b.toml",
        _write("b.toml", b"\xff\xfe\x00"),
    ),
    case("run-seed-negative", "run --seed -3", "--seed", usage=True),
    # ---------------------------------------------------------------- reproduce
    case("reproduce-out-is-a-file", "reproduce --quick --out {tmp}/afile", "{tmp}/afile", AFILE),
    case(
        "reproduce-out-parent-is-a-file",
        "reproduce --quick --out {tmp}/afile/out",
        "{tmp}/afile",
        AFILE,
    ),
    case(
        "reproduce-out-holds-a-run-without-resume",
        "reproduce --quick --out {shared}/rep",
        "--resume",
    ),
    case(
        "reproduce-controller-unknown",
        "reproduce --quick --out {tmp}/out --controller sevro",
        "--controller",
    ),
    case("reproduce-ablation-without-paired", "reproduce --quick --ablation", "--paired"),
    case(
        "reproduce-config-missing",
        "reproduce --quick --config {tmp}/missing.toml",
        "{tmp}/missing.toml",
    ),
    case(
        "reproduce-config-not-toml",
        "reproduce --quick --config {tmp}/bad.toml --out {tmp}/out",
        "{tmp}/bad.toml",
        NOT_TOML,
    ),
    case(
        "reproduce-scheduler-malformed",
        "reproduce --quick --scheduler nonsense --out {tmp}/out",
        "--scheduler",
    ),
    case(
        "reproduce-scheduler-unreachable",
        "reproduce --quick --scheduler tcp://127.0.0.1:{port} --out {tmp}/out",
        "--scheduler",
        scheduler_timeout="1s",
    ),
    case("reproduce-paired-negative", "reproduce --paired -1", "--paired", usage=True),
    case(
        "reproduce-segments-per-fruit-too-many",
        "reproduce --quick --segments-per-fruit 13 --out {tmp}/out",
        "--segments-per-fruit must be in 1..12",
    ),
    case(
        "reproduce-segments-per-fruit-with-dmp",
        "reproduce --quick --segments-per-fruit 2 --dmp {dmp} --out {tmp}/out",
        "--dmp is for --robot",
    ),
    case(
        "run-new-fruit-without-session",
        "run --new-fruit",
        "--new-fruit is for --session STORE",
    ),
    case(
        "run-session-with-render",
        "run --session {tmp}/s --render {tmp}/t.gif",
        "--render and --session",
    ),
    case("reproduce-workers-zero", "reproduce --workers 0", "--workers", usage=True),
    case(
        "reproduce-out-read-only-folder",
        "reproduce --quick --out {tmp}/ro/out",
        "{tmp}/ro",
        _mkdir("ro"),
        read_only="ro",
    ),
    # ---------------------------------------------------------------- report
    case("report-out-missing", "report {tmp}/out --no-render", "{tmp}/out"),
    case("report-out-is-a-file", "report {tmp}/afile --no-render", "{tmp}/afile", AFILE),
    case("report-out-no-results", "report {tmp}/adir --no-render", "results.json", ADIR),
    case(
        "report-results-truncated",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/results.json",
        _all(REP, _truncate("rep/results.json", 100)),
    ),
    case(
        "report-results-empty",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/results.json",
        _all(REP, _write("rep/results.json", "")),
    ),
    case(
        "report-results-missing-config",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/results.json",
        _all(REP, _edit_json("rep/results.json", lambda d: d.pop("config"))),
    ),
    case(
        "report-results-json-list",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/results.json",
        _all(REP, _write("rep/results.json", "[]")),
    ),
    case(
        "report-results-bad-config",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/results.json",
        _all(REP, _edit_json("rep/results.json", lambda d: d["config"].update(bogus=1))),
    ),
    case(
        "report-classifier-missing-key",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/classifier.json",
        _all(REP, _edit_json("rep/classifier.json", lambda d: d.pop("scaler"))),
    ),
    case(
        "report-classifier-is-a-dmp",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/classifier.json",
        _all(REP, _copy("dmp.json", "rep/classifier.json")),
    ),
    case(
        "report-classifier-missing",
        "report {tmp}/rep --no-render",
        "classifier.json",
        _all(REP, lambda tmp, shared: (tmp / "rep" / "classifier.json").unlink()),
    ),
    case(
        "report-store-not-a-store",
        "report {tmp}/rep --no-render",
        "{tmp}/rep/store/dataset",
        _all(REP, lambda tmp, shared: shutil.rmtree(tmp / "rep" / "store" / "dataset" / "meta")),
    ),
    case(
        "report-store-truncated-trial",
        "report {tmp}/rep --no-render",
        "episode_000001.parquet",
        _all(REP, _truncate_trial("rep/store/dataset")),
    ),
    case(
        "report-out-read-only",
        "report {tmp}/rep --no-render",
        "{tmp}/rep",
        REP,
        read_only="rep",
    ),
    # ---------------------------------------------------------------- export
    case("export-store-mistyped", "export {tmp}/stroe {tmp}/b.mcap", "{tmp}/stroe"),
    case("export-store-is-a-file", "export {tmp}/afile {tmp}/b.mcap", "{tmp}/afile", AFILE),
    case(
        "export-store-without-trials", "export {tmp}/e {tmp}/b.mcap", "{tmp}/e", _empty_store("e")
    ),
    case(
        "export-store-truncated-trial",
        "export {tmp}/store {tmp}/b.mcap",
        "episode_000001.parquet",
        _all(STORE, _truncate_trial("store")),
    ),
    case("export-format-unknown", "export {store} {tmp}/b.bag --format bag", "--format"),
    case("export-path-exists", "export {store} {tmp}/afile", "{tmp}/afile", AFILE),
    case(
        "export-path-parent-is-a-file",
        "export {store} {tmp}/afile/b.mcap",
        "{tmp}/afile",
        AFILE,
    ),
    # ---------------------------------------------------------------- import
    case("import-recording-missing", "import {tmp}/missing.mcap {tmp}/s", "{tmp}/missing.mcap"),
    case("import-csv-empty", "import {tmp}/e.csv {tmp}/s", "{tmp}/e.csv", _write("e.csv", "")),
    case("import-folder-not-a-bag", "import {tmp}/adir {tmp}/s", "{tmp}/adir", ADIR),
    case("import-label-unknown", "import {bag} {tmp}/s --label banana", "--label"),
    case("import-store-is-a-file", "import {bag} {tmp}/afile", "{tmp}/afile", AFILE),
    case("import-store-not-a-store", "import {bag} {tmp}/junk", "{tmp}/junk", JUNK),
    # ---------------------------------------------------------------- calibrate
    # Every input is checked against the others before --out is made ({tmp}/cal stays absent).
    case(
        "calibrate-priors-path-unknown",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "{tmp}/p.toml': field 'parameter[0].path': 'tissue.pulp.tougness.median' (parameter "
        "'pulp_toughness') names no scenario value: [tissue.pulp] has no key 'tougness'; the "
        "nearest valid keys: toughness",
        _priors((PULP_PATH, 'path = "tissue.pulp.tougness.median"')),
    ),
    case(
        "calibrate-priors-path-a-table",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "'parameter[0].path': 'tissue.pulp.toughness' (parameter 'pulp_toughness') is a table",
        _priors((PULP_PATH, 'path = "tissue.pulp.toughness"')),
    ),
    case(
        "calibrate-priors-path-an-integer",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "'parameter[0].path': 'fruit.segments' (parameter 'pulp_toughness') holds the integer 12",
        _priors((PULP_PATH, 'path = "fruit.segments"')),
    ),
    case(
        "calibrate-priors-path-unset-in-a-model",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "'tissue.peel.modulus' is not set in model 'wall'",
        _priors(('models = ["foam"]\nsource = "orange punch', 'source = "orange punch')),
    ),
    case(
        "calibrate-priors-path-malformed",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[0].path': must be the dotted keys of a scenario value",
        _priors((PULP_PATH, 'path = "tissue..pulp"')),
    ),
    case(
        "calibrate-priors-low-not-below-high",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[0].high': must exceed low = 300.0 (parameter 'pulp_toughness'); "
        "got 200.0",
        _priors(("low = 20.0", "low = 300.0")),
    ),
    case(
        "calibrate-priors-log-low-not-positive",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[0].low': a log scale needs low > 0",
        _priors(("low = 20.0", "low = 0.0")),
    ),
    case(
        "calibrate-priors-model-unknown",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[13].models': each must be one of the models wall, foam (parameter "
        "'peel_modulus'); got ['faom']",
        _priors(('models = ["foam"]', 'models = ["faom"]')),
    ),
    case(
        "calibrate-priors-model-override-unknown-key",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "unknown key 'models.wall.scenario.tissue.albedoo' (remove it or check its spelling; "
        "the nearest valid keys: albedo",
        _priors(('{ albedo = "wall"', '{ albedoo = "wall"')),
    ),
    case(
        "calibrate-priors-model-override-bad-value",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'models.foam.scenario.tissue.slot_relaxation': Input should be less than or "
        "equal to 0.1; got 3.0",
        _priors(("slot_relaxation = 0.003", "slot_relaxation = 3.0")),
    ),
    case(
        "calibrate-priors-duplicate-name",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[1].name': names must be unique; got 'pulp_toughness', the name of "
        "parameter[0] too",
        _priors(('name = "peel_toughness"', 'name = "pulp_toughness"')),
    ),
    case(
        "calibrate-priors-duplicate-path",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[1].path': 'tissue.pulp.toughness.median' is set by parameter[0]",
        _priors(('path = "tissue.peel.toughness.median"', PULP_PATH)),
    ),
    case(
        "calibrate-priors-range-refused-everywhere",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "field 'parameter[2]': the scenario refuses every value of the range [2.5, 3.0] of "
        "'peel_friction' (tissue.peel.friction) in model 'wall'",
        _priors(("low = 0.16\nhigh = 0.6", "low = 2.5\nhigh = 3.0")),
    ),
    case(
        "calibrate-priors-unknown-key",
        "calibrate --priors {tmp}/p.toml --out {tmp}/cal",
        "unknown key 'parameter[0].hihg' (remove it or check its spelling; the nearest valid "
        "keys: high",
        _priors(("high = 200.0", "hihg = 200.0")),
    ),
    case(
        "calibrate-targets-count-past-size",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'dataset.success': 155 exceeds sizes.dataset = 111",
        _targets(("success = 55", "success = 155")),
    ),
    case(
        "calibrate-targets-confusion-shape",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'table1.test_confusion': must be 2 rows (actual peel, actual pulp) of 2 counts "
        "(predicted peel, predicted pulp), [[tp, fn], [fp, tn]]; got [[174, 66], [65]]",
        _targets(("[65, 199]", "[65]")),
    ),
    case(
        "calibrate-targets-confusion-negative",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'table1.test_confusion[0][1]': Input should be greater than or equal to 0",
        _targets(("[174, 66]", "[174, -66]")),
    ),
    case(
        "calibrate-targets-confusion-empty-row",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'table1.test_confusion[0]': the row of actual peel holds no sample",
        _targets(("[174, 66]", "[0, 0]")),
    ),
    case(
        "calibrate-targets-confusion-against-misclassification",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'table1.test_misclassification': must agree with test_confusion's 0.2599",
        _targets(("test_misclassification = 0.26", "test_misclassification = 0.36")),
    ),
    case(
        "calibrate-targets-splits-zero",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'table1.splits': Input should be greater than or equal to 1; got 0",
        _targets(("splits = 1 ", "splits = 0 ")),
    ),
    case(
        "calibrate-targets-sizes-against-the-protocol",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'sizes.n_test': n_test must leave at least n_folds training trials",
        _targets(("n_test = 21", "n_test = 105")),
    ),
    case(
        "calibrate-targets-held-out-not-a-boolean",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "field 'closed_loop.held_out': Input should be a valid boolean; got 'yes'",
        _targets(("held_out = true", 'held_out = "yes"')),
    ),
    case(
        "calibrate-targets-fit-nothing",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "{tmp}/t.toml': held_out: every stage given is held out",
        _write(
            "t.toml",
            "[dataset]\nsuccess = 55\nheld_out = true\n",
        ),
    ),
    case(
        "calibrate-targets-unknown-key",
        "calibrate --targets {tmp}/t.toml --out {tmp}/cal",
        "unknown key 'nominal.stcuk' (remove it or check its spelling; the nearest valid keys: "
        "stuck",
        _targets(("stuck = 7", "stcuk = 7")),
    ),
    case(
        "calibrate-config-unknown-key",
        "calibrate --config {tmp}/typo.toml --out {tmp}/cal",
        "unknown key 'radius_typo'",
        UNKNOWN_KEY_TOML,
    ),
    case(
        "calibrate-config-extends-missing",
        "calibrate --config {tmp}/orphan.toml --out {tmp}/cal",
        "{tmp}/nowhere.toml' does not exist (extended by '{tmp}/orphan.toml')",
        _write("orphan.toml", 'extends = "nowhere.toml"\n'),
    ),
    case(
        "calibrate-config-peel-field-nearest",
        "calibrate --config {tmp}/c.toml --out {tmp}/cal",
        "unknown key 'tissue.peel.fricton' (remove it or check its spelling; the nearest valid "
        "keys: friction",
        _write("c.toml", 'extends = "paper.toml"\n[tissue.peel]\nfricton = 0.3\n'),
    ),
    # ---------------------------------------------------------------- ablation
    case(
        "ablation-controllers-unknown",
        "ablation --controllers paper,sevro --out {tmp}/out",
        "--controllers",
    ),
    case("ablation-controllers-empty", "ablation --controllers , --out {tmp}/out", "--controllers"),
    case(
        "ablation-controllers-twice",
        "ablation --controllers paper,paper --out {tmp}/out",
        "--controllers",
    ),
    case(
        "ablation-versus-not-a-row",
        "ablation --controllers paper,robust --versus memory --out {tmp}/out",
        "--versus 'memory' is not a row of the table; expected one of paper, robust",
    ),
    case("ablation-out-is-a-file", "ablation --out {tmp}/afile", "{tmp}/afile", AFILE),
    case(
        "ablation-out-holds-trials-without-resume",
        "ablation --out {tmp}/abl",
        "--resume",
        _copy("rep", "abl/protocol"),
    ),
    case(
        "ablation-config-missing",
        "ablation --config {tmp}/missing.toml --out {tmp}/out",
        "{tmp}/missing.toml",
    ),
    case(
        "ablation-config-unknown-controller",
        "ablation --config {tmp}/ctl.toml --out {tmp}/out",
        "{tmp}/ctl.toml",
        BAD_CONTROLLER_TOML,
    ),
    case("ablation-trials-zero", "ablation --trials 0", "--trials", usage=True),
    case(
        "learn-top-exceeds-directions",
        "learn --directions 2 --top 3 --out {tmp}/out",
        "--top 3 exceeds --directions 2",
    ),
    case("learn-init-unknown", "learn --init random --out {tmp}/out", "--init"),
    case("learn-step-size-zero", "learn --step-size 0 --out {tmp}/out", "--step-size"),
    case("learn-noise-negative", "learn --noise -1 --out {tmp}/out", "--noise"),
    case("learn-torn-reward-too-low", "learn --torn-reward -20 --out {tmp}/out", "--torn-reward"),
    case("learn-out-is-a-file", "learn --out {tmp}/afile", "{tmp}/afile", AFILE),
    case(
        "learn-worlds-missing",
        "learn --worlds {tmp}/missing.toml --out {tmp}/out",
        "{tmp}/missing.toml",
    ),
    case(
        "learn-worlds-folder-without-worlds",
        "learn --worlds {tmp}/adir --out {tmp}/out",
        "{tmp}/adir",
        ADIR,
    ),
    case("learn-iterations-zero", "learn --iterations 0", "--iterations", usage=True),
    case("learn-workers-zero", "learn --workers 0", "--workers", usage=True),
    case(
        "ablation-segments-per-fruit-negative",
        "ablation --segments-per-fruit -1 --out {tmp}/out",
        "--segments-per-fruit must be in 1..12",
    ),
    # ---------------------------------------------------------------- ensemble
    case("ensemble-no-configs", "ensemble", "CONFIGS"),
    case("ensemble-config-missing", "ensemble {tmp}/missing.toml", "{tmp}/missing.toml"),
    case("ensemble-config-not-toml", "ensemble {tmp}/bad.toml", "{tmp}/bad.toml", NOT_TOML),
    case(
        "ensemble-controller-unknown",
        "ensemble {tmp}/w.toml --controller sevro",
        "--controller",
        WORLD_TOML,
    ),
    case(
        "ensemble-controller-none",
        "ensemble {tmp}/w.toml --controller none",
        "--controller",
        WORLD_TOML,
    ),
    case(
        "ensemble-config-names-no-controller",
        "ensemble {tmp}/none.toml",
        "{tmp}/none.toml",
        _write("none.toml", 'extends = "paper.toml"\n[control]\ncontroller = "none"\n'),
    ),
    case(
        "ensemble-worlds-share-a-name",
        "ensemble {tmp}/a/w.toml {tmp}/b/w.toml",
        "{tmp}/b/w.toml",
        _all(
            _write("a/w.toml", 'extends = "paper.toml"\n'),
            _write("b/w.toml", 'extends = "paper.toml"\nseed = 3\n'),
        ),
    ),
    case(
        "ensemble-out-holds-a-world-without-resume",
        "ensemble {tmp}/w.toml --out {tmp}/ens",
        "--resume",
        _all(WORLD_TOML, _copy("rep", "ens/w")),
    ),
    case(
        "ensemble-json-wrong-suffix",
        "ensemble {tmp}/w.toml --json {tmp}/t.txt",
        "--json",
        WORLD_TOML,
    ),
    case(
        "ensemble-json-folder-missing",
        "ensemble {tmp}/w.toml --json {tmp}/nodir/t.json",
        "{tmp}/nodir",
        WORLD_TOML,
    ),
    case(
        "ensemble-figure-wrong-suffix",
        "ensemble {tmp}/w.toml --figure {tmp}/f.gif",
        "--figure",
        WORLD_TOML,
    ),
    case("ensemble-from-json-missing", "ensemble --from-json {tmp}/m.json", "{tmp}/m.json"),
    case(
        "ensemble-from-json-no-rows",
        "ensemble --from-json {tmp}/e.json",
        "{tmp}/e.json",
        _write("e.json", "[]"),
    ),
    case(
        "ensemble-from-json-row-lacks-a-key",
        "ensemble --from-json {tmp}/r.json",
        "{tmp}/r.json",
        _write("r.json", '[{"world": "w"}]'),
    ),
    case(
        "ensemble-from-json-with-json",
        "ensemble --from-json {tmp}/e.json --json {tmp}/o.json",
        "--json",
        _write("e.json", "[]"),
    ),
    case("ensemble-paired-zero", "ensemble {tmp}/w.toml --paired 0", "--paired", usage=True),
    # ---------------------------------------------------------------- info
    case("info-extra-argument", "info extra", "extra", usage=True),
]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _values(tmp: Path, shared: Path) -> dict[str, str]:
    rep = shared / "rep"
    return {
        "tmp": str(tmp),
        "shared": str(shared),
        "store": str(rep / "store" / "dataset"),
        "clf": str(rep / "classifier.json"),
        "dmp": str(shared / "dmp.json"),
        "demo": str(shared / "demo.csv"),
        "bag": str(shared / "bag.mcap"),
        "port": str(_closed_port()),
    }


@contextlib.contextmanager
def _scheduler_timeout(timeout: str | None) -> Iterator[None]:
    if timeout is None:
        yield
        return
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": timeout}):
        yield


@contextlib.contextmanager
def _read_only(folder: Path | None) -> Iterator[None]:
    """``folder`` made read-only by chmod (the case is skipped where that has no effect)."""
    if folder is None:
        yield
        return
    folder.chmod(0o555)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("chmod does not make a folder read-only here (running as root)")
        yield
    finally:
        folder.chmod(0o755)


def _as_if_read_only(monkeypatch: pytest.MonkeyPatch) -> Callable[[Path | None], Any]:
    """``folder`` answered as read-only by ``os.access``, as a non-root user would see it.

    The checks ask ``os.access`` before they write; where chmod cannot make a folder
    read-only (root), this shows that they refuse it, and still that nothing is written.
    """

    @contextlib.contextmanager
    def read_only(folder: Path | None) -> Iterator[None]:
        assert folder is not None
        real = os.access
        root = os.path.abspath(folder)

        def access(path: Any, mode: int, *args: Any, **kwargs: Any) -> bool:
            inside = os.path.abspath(path) == root or os.path.abspath(path).startswith(
                root + os.sep
            )
            if inside and mode & os.W_OK:
                return False
            return real(path, mode, *args, **kwargs)

        monkeypatch.setattr(os, "access", access)
        yield

    return read_only


def _run_case(
    c: Case,
    shared: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    read_only: Callable[[Path | None], Any] = _read_only,
) -> None:
    tmp = tmp_path / "case"
    tmp.mkdir()
    c.setup(tmp, shared)
    values = _values(tmp, shared)
    args = [a.format(**values) for a in c.args]
    culprit = c.culprit.format(**values)
    monkeypatch.chdir(tmp)  # a default output (classifier.json, out/, ...) would land here
    with read_only(tmp / c.read_only if c.read_only else None):
        before = (_snapshot(tmp_path), _snapshot(shared))
        with _scheduler_timeout(c.scheduler_timeout):
            result = RUNNER.invoke(app, args)
        after = (_snapshot(tmp_path), _snapshot(shared))
    assert isinstance(result.exception, SystemExit), result.exception  # no uncaught error
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    if c.usage:  # typer's own usage error: a usage block naming the flag
        assert "Usage:" in result.stderr and culprit in result.stderr, result.stderr
    else:
        lines = result.stderr.splitlines()
        assert len(lines) == 1, result.stderr
        assert lines[0].startswith("edgecut: error: "), lines[0]
        assert culprit in lines[0], (culprit, lines[0])
        assert result.stdout == "", "refused before any work"
    assert after == before, "a file or folder was created or changed"


def test_the_table_covers_every_command_and_has_unique_ids() -> None:
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 40
    commands = {c.args[0] for c in CASES}
    assert commands >= {
        "demo", "fit-dmp", "collect", "train", "evaluate", "run", "reproduce", "report",
        "export", "import", "info", "calibrate", "ablation", "ensemble",
    }  # fmt: skip


@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_line_naming_the_culprit_and_changes_nothing(
    c: Case, shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _run_case(c, shared, tmp_path, monkeypatch)


READ_ONLY = [c for c in CASES if c.read_only]


@pytest.mark.parametrize("c", READ_ONLY, ids=[c.id for c in READ_ONLY])
def test_a_folder_os_access_calls_read_only_is_refused_before_any_work(
    c: Case, shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _run_case(c, shared, tmp_path, monkeypatch, _as_if_read_only(monkeypatch))


# --------------------------------------------------------------------------------------
# Real processes, --debug, Ctrl-C, the error lines, warnings
# --------------------------------------------------------------------------------------


def _edgecut(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "edgecut.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


def test_a_real_process_prints_one_line_and_no_traceback(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x\n")
    for args, culprit in (
        (["reproduce", "--quick", "--out", "afile"], "'afile' is a file; expected a folder"),
        (["train", "stroe"], "'stroe' does not exist"),
    ):
        done = _edgecut(*args, cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr + done.stdout
        lines = done.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("edgecut: error: "), done.stderr
        assert culprit in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_debug_keeps_the_traceback(tmp_path: Path) -> None:
    from edgecut.exceptions import EdgecutError

    result = RUNNER.invoke(app, ["--debug", "train", str(tmp_path / "stroe")])
    assert isinstance(result.exception, EdgecutError)
    assert "stroe" in str(result.exception)
    assert not (tmp_path / "stroe").exists()


def _interrupt(*args: object, **kwargs: object) -> None:
    raise KeyboardInterrupt


def test_ctrl_c_says_what_was_kept_and_how_to_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import edgecut.campaign
    import edgecut.protocol.paper

    monkeypatch.setattr(edgecut.campaign, "run_campaign", _interrupt)
    monkeypatch.setattr(edgecut.protocol.paper, "run_campaign", _interrupt)
    for args, kept in (
        (["collect", "--trials", "2", "--out", str(tmp_path / "s")], tmp_path / "s"),
        (
            ["reproduce", "--quick", "--workers", "1", "--out", str(tmp_path / "o")],
            tmp_path / "o" / "store",
        ),
        (["ablation", "--quick", "--workers", "1", "--out", str(tmp_path / "a")], tmp_path / "a"),
        (
            ["ensemble", str(ROOT / "configs" / "paper.toml"), "--quick", "--workers", "1"]
            + ["--out", str(tmp_path / "e")],
            tmp_path / "e",
        ),
    ):
        result = RUNNER.invoke(app, args)
        assert result.exit_code == 130, result.output
        assert result.stderr.splitlines()[-1] == (
            f"edgecut: interrupted; the trials finished so far are in {str(kept)!r}; rerun "
            "the same command with --resume to run only the missing ones"
        )
        assert "Traceback" not in result.output


def test_ctrl_c_in_a_real_process_keeps_the_finished_trials(tmp_path: Path) -> None:
    from edgecut.store import TrialStore

    first = tmp_path / "store" / "data" / "chunk-000" / "episode_000000.parquet"
    log = tmp_path / "stderr.txt"
    with log.open("w") as stderr:  # a file, not a pipe nobody reads while the trials run
        proc = subprocess.Popen(
            # A shell without job control starts a background job (a CI runner's, say) with
            # SIGINT ignored, and Python keeps an ignored SIGINT ignored: the child restores
            # Python's own handler, as an interactive terminal's process has it.
            [
                sys.executable,
                "-c",
                "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                "from edgecut.cli import main; main()",
                "collect",
                "-n",
                "500",
                "--out",
                "store",
            ],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            text=True,
            start_new_session=True,  # its own process group, as a terminal's Ctrl-C reaches
        )
        try:
            give_up = time.monotonic() + 600.0  # only a guard against a hung process
            while not first.exists() and proc.poll() is None and time.monotonic() < give_up:
                time.sleep(0.05)
            assert first.exists(), f"no trial was stored: {log.read_text()}"
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    err = log.read_text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    last = err.splitlines()[-1]
    assert last.startswith("edgecut: interrupted; the trials finished so far"), err
    assert "--resume" in last
    assert 1 <= len(TrialStore(tmp_path / "store", mode="r")) < 500


def test_the_error_line_names_the_file_and_gives_the_exit_code() -> None:
    from edgecut._cli import EXIT_BAD_INPUT, EXIT_RUN_FAILED, one_line
    from edgecut.campaign import CampaignError
    from edgecut.store import TrialExistsError

    full = OSError(errno.ENOSPC, "No space left on device", "out/results.json")
    assert one_line(full) == ("No space left on device: 'out/results.json'", EXIT_RUN_FAILED)
    denied = PermissionError(errno.EACCES, "Permission denied", "a", None, "b")
    assert one_line(denied) == ("Permission denied: 'a' -> 'b'", EXIT_BAD_INPUT)
    exists = TrialExistsError("store 's' holds 3 trial(s); pass resume=True to run the rest")
    assert one_line(exists)[0] == "store 's' holds 3 trial(s); pass --resume to run the rest"
    assert one_line(CampaignError("2 trials failed", {1: "x"}))[1] == EXIT_RUN_FAILED
    assert one_line(KeyError("coef")) == ("missing key 'coef'", EXIT_BAD_INPUT)
    assert one_line(ValueError("two\n  lines")) == ("two lines", EXIT_BAD_INPUT)


def test_a_corrupt_trial_is_one_warning_line_and_resume_runs_it_again(tmp_path: Path) -> None:
    from edgecut.store import TrialStore

    args = ["collect", "--trials", "2", "--out", str(tmp_path / "s")]
    assert RUNNER.invoke(app, args).exit_code == 0
    _truncate_trial("s", index=0)(tmp_path, tmp_path)
    result = RUNNER.invoke(app, [*args, "--resume"])
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith("edgecut: warning: "), result.stderr
    assert "episode_000000.parquet" in warnings[0]
    store = TrialStore(tmp_path / "s", mode="r")
    assert store.corrupt == [] and store.indices() == [0, 1]


# --------------------------------------------------------------------------------------
# The good inputs still work, and the read-only commands change nothing they read
# --------------------------------------------------------------------------------------


def test_good_inputs_still_work_and_read_only_commands_change_nothing(
    shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rep = tmp_path / "rep"
    shutil.copytree(shared / "rep", rep)
    inputs = _snapshot(rep)
    monkeypatch.chdir(tmp_path)
    store, clf = rep / "store" / "dataset", rep / "classifier.json"
    for args in (
        ["train", str(store), "--out", str(tmp_path / "c.json")],
        ["evaluate", str(store), "--folds", "3", "--n-test", "3"],
        ["export", str(store), str(tmp_path / "bag")],
        ["report", str(rep), "--no-render"],
        ["run", "--seed", "1", "--classifier", str(clf), "--controller", "servo"],
        ["info"],
    ):
        result = RUNNER.invoke(app, args)
        assert result.exit_code == 0, (args, result.output)
        assert "edgecut: error" not in result.output
    after = _snapshot(rep)
    assert {k: v for k, v in after.items() if k in inputs} == inputs, "an input changed"
    added = {k.split("/")[0] for k in set(after) - set(inputs)}
    assert added <= {"report.html", "tables.md", "figures", "render"}
    assert (tmp_path / "c.json").is_file() and (tmp_path / "bag").is_dir()


# --------------------------------------------------------------------------------------
# collect --scheduler and export's one-file PATH (cases run like the table's)
# --------------------------------------------------------------------------------------

STORE_CLI_CASES = [
    case(
        "collect-scheduler-malformed",
        "collect --trials 1 --scheduler nonsense --out {tmp}/s",
        "--scheduler",
    ),
    case(
        "collect-scheduler-unreachable",
        "collect --trials 1 --scheduler tcp://127.0.0.1:{port} --out {tmp}/s",
        "--scheduler",
        scheduler_timeout="1s",
    ),
    case(
        "export-path-suffix-against-format",
        "export {store} {tmp}/b.mcap --format sqlite3",
        "--format",
    ),
]


@pytest.mark.parametrize("c", STORE_CLI_CASES, ids=[c.id for c in STORE_CLI_CASES])
def test_collect_scheduler_and_export_suffix_errors_are_one_line(
    c: Case, shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _run_case(c, shared, tmp_path, monkeypatch)


def test_collect_runs_on_a_dask_scheduler(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from edgecut.store import TrialStore

    local = tmp_path / "local"
    args = ["collect", "--trials", "2"]
    assert RUNNER.invoke(app, [*args, "--out", str(local)]).exit_code == 0
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        result = RUNNER.invoke(
            app, [*args, "--out", str(tmp_path / "d"), "--scheduler", cluster.scheduler_address]
        )
    assert result.exit_code == 0, result.output
    on_dask = TrialStore(tmp_path / "d", mode="r")
    assert on_dask.indices() == [0, 1]
    for i in (0, 1):
        assert (
            on_dask.path_of(i).read_bytes() == TrialStore(local, mode="r").path_of(i).read_bytes()
        )


# --------------------------------------------------------------------------------------
# calibrate: every key of the shipped targets and priors files, mutated (cases run like
# the table's, through the command: one line naming the file and the key, nothing written)
# --------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    """``v`` as a TOML value (inline tables and arrays; JSON strings are TOML strings)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def _leaves(data: Any, loc: tuple[str | int, ...] = ()) -> Iterator[tuple[str | int, ...]]:
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*loc, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, (*loc, i))
    else:
        yield loc


def _dotted(loc: tuple[str | int, ...]) -> str:
    return "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in loc).lstrip(".")


def _mutated(src: str, name: str, loc: tuple[str | int, ...], value: Any) -> Setup:
    """``tmp / name``: the shipped ``configs/src`` with the value at ``loc`` replaced."""

    def setup(tmp: Path, shared: Path) -> None:
        import tomllib

        data = tomllib.loads(_shipped(src).read_text(encoding="utf-8"))
        node = data
        for k in loc[:-1]:
            node = node[k]
        node[loc[-1]] = value
        text = "".join(f"{k} = {_toml_value(v)}\n" for k, v in data.items())
        (tmp / name).write_text(text, encoding="utf-8")

    return setup


def _bad_value(value: Any) -> Any:
    """A value of the wrong type for the key: a number for a string, else a string."""
    return 3 if isinstance(value, str) else "bad"


def _key_cases() -> list[Case]:
    """A case per key of the shipped targets and priors files, and per parameter path."""
    import tomllib

    out = []
    for src, flag, name in (
        ("targets/paper.toml", "--targets", "t.toml"),
        ("priors/paper.toml", "--priors", "p.toml"),
    ):
        data = tomllib.loads(_shipped(src).read_text(encoding="utf-8"))
        args = f"calibrate {flag} {{tmp}}/{name} --out {{tmp}}/cal"
        for loc in _leaves(data):
            node: Any = data
            for k in loc:
                node = node[k]
            key = _dotted(loc)
            culprit = f"{{tmp}}/{name}': field '{key}': "
            out.append(
                case(
                    f"{flag[2:]}-{key}",
                    args,
                    culprit,
                    _mutated(src, name, loc, 3 if isinstance(node, str) else "bad"),
                )
            )
        for j, param in enumerate(data.get("parameter", [])):  # each path's last key mistyped
            typo = param["path"] + "x"
            culprit = (
                f"{{tmp}}/{name}': field 'parameter[{j}].path': {typo!r} (parameter "
                f"{param['name']!r}) names no scenario value"
            )
            setup = _mutated(src, name, ("parameter", j, "path"), typo)
            out.append(case(f"priors-parameter[{j}].path-mistyped", args, culprit, setup))
    return out


KEY_CASES = _key_cases()


def test_every_key_of_the_shipped_calibration_files_is_checked() -> None:
    ids = {c.id for c in KEY_CASES}
    assert len(ids) == len(KEY_CASES) > 100
    for key in ("targets-table1.test_confusion[1][0]", "priors-parameter[14].source"):
        assert key in ids
    assert "priors-models.foam.scenario.tissue.peel.crush_stress.sigma" in ids


@pytest.mark.parametrize("c", KEY_CASES, ids=[c.id for c in KEY_CASES])
def test_a_bad_value_of_any_key_of_the_targets_or_priors_names_it(
    c: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    nothing = tmp_path / "shared"
    nothing.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    _run_case(c, nothing, work, monkeypatch)


def test_the_shipped_calibration_files_pass_every_check() -> None:
    from edgecut.calibrate.inputs import check_calibration
    from edgecut.calibrate.priors import load_priors
    from edgecut.calibrate.targets import load_targets
    from edgecut.config import load_scenario

    for config in ("calibrated/base.toml", "paper.toml", "harder_noisy.toml"):
        check_calibration(
            load_scenario(_shipped(config)),
            load_targets(_shipped("targets/paper.toml")),
            load_priors(_shipped("priors/paper.toml")),
            targets_file="t",
            priors_file="p",
        )


# --------------------------------------------------------------------------------------
# edgecut ensemble (and scripts/ensemble_table.py, its wrapper): every world of the
# ensemble list checked before the first runs
# --------------------------------------------------------------------------------------


def _renamed_world(name: str, world: str = "world-02") -> Setup:
    def setup(tmp: Path, shared: Path) -> None:
        text = _shipped(f"calibrated/{world}.toml").read_text(encoding="utf-8")
        text = text.replace(f'name = "paper-posterior-{world[-2:]}"', f'name = "{name}"')
        (tmp / "world-09.toml").write_text(text, encoding="utf-8")

    return setup


WORLD_01 = "{configs}/calibrated/world-01.toml"
ENSEMBLE_CASES = [
    case(
        "ensemble-world-missing",
        f"{WORLD_01} {{tmp}}/missing.toml",
        "scenario file '{tmp}/missing.toml' does not exist",
    ),
    case(
        "ensemble-world-not-a-scenario",
        f"{WORLD_01} {{tmp}}/typo.toml",
        "invalid scenario '{tmp}/typo.toml': unknown key 'radius_typo'",
        UNKNOWN_KEY_TOML,
    ),
    case(
        "ensemble-folder-without-worlds",
        "{tmp}/adir",
        "ensemble folder '{tmp}/adir' holds no world-NN.toml",
        ADIR,
    ),
    case(
        "ensemble-two-worlds-of-one-name",
        f"{WORLD_01} {{tmp}}/w/world-01.toml",
        "world file '{tmp}/w/world-01.toml': its name 'world-01' is world file "
        "'{configs}/calibrated/world-01.toml''s too",
        _edit_shipped("calibrated/world-01.toml", "w/world-01.toml"),
    ),
    case(
        "ensemble-draws-of-two-bases",
        "{configs}/calibrated {tmp}/world-09.toml",
        "world file '{tmp}/world-09.toml': field 'name': a posterior draw of 'other' "
        "('other-posterior-02'); expected one of 'paper'",
        _renamed_world("other-posterior-02"),
    ),
    case(
        "ensemble-world-controller-unknown",
        f"{WORLD_01} {{tmp}}/ctl.toml",
        "invalid scenario '{tmp}/ctl.toml': field 'control.controller' must be one of",
        BAD_CONTROLLER_TOML,
    ),
]


@pytest.mark.parametrize("c", ENSEMBLE_CASES, ids=[c.id for c in ENSEMBLE_CASES])
def test_a_bad_ensemble_list_is_one_line_before_any_world_runs(
    c: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import edgecut.protocol
    from edgecut.config import config_dir

    ran: list[object] = []
    monkeypatch.setattr(edgecut.protocol, "run_ensemble", lambda *a, **k: ran.append(a))
    tmp = tmp_path / "case"
    tmp.mkdir()
    c.setup(tmp, tmp_path)
    values = {"tmp": str(tmp), "configs": str(config_dir())}
    args = [a.format(**values) for a in c.args]
    before = _snapshot(tmp_path)
    result = RUNNER.invoke(app, ["ensemble", *args, "--out", str(tmp / "out")])
    assert isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("edgecut: error: "), result.stderr
    assert c.culprit.format(**values) in lines[0], lines[0]
    assert result.stdout == "" and ran == [], "refused before any world ran"
    assert _snapshot(tmp_path) == before


def test_an_ensemble_list_expands_folders_and_keeps_its_order() -> None:
    from edgecut.calibrate.ensemble import load_worlds
    from edgecut.config import config_dir

    worlds = load_worlds([config_dir() / "calibrated", config_dir() / "harder_noisy.toml"])
    assert [w.name for w in worlds] == [f"world-{k:02d}" for k in range(1, 9)] + ["harder_noisy"]
    assert worlds[0].scenario.name == "paper-posterior-01"
