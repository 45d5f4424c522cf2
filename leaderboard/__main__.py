"""Command line: ``python -m leaderboard {evaluate,submit,show,references,ceiling}`` (see
leaderboard/README.md)."""

# First, before any other import: the evaluator never imports from the working directory.
# ``python -m`` puts it on sys.path, where a submitter's ``csv.py`` next to the detector would
# be imported here, unsandboxed. Relative entries go too; the directory holding this very
# package stays (running from the checkout is the evaluator's own code). The console script
# has its bin directory there instead, and the same filter. PYTHONSAFEPATH (Python >= 3.11)
# does the same for the Python processes the evaluator starts (the --jobs workers).
import os as _os
import sys as _sys

_OWN_ROOT = _os.path.dirname(_os.path.dirname(_os.path.realpath(__file__)))
_CWD = _os.path.realpath(_os.getcwd())
_sys.path[:] = [
    entry
    for entry in _sys.path
    if _os.path.isabs(entry)
    and (_os.path.realpath(entry) == _OWN_ROOT or _os.path.realpath(entry) != _CWD)
]
_os.environ["PYTHONSAFEPATH"] = "1"

import argparse  # noqa: E402 - after the sys.path filter, on purpose (every import below)
import csv  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from collections.abc import Mapping  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from fdi_gym.benchmark.splits import (  # noqa: E402
    SECRET_ENV,
    SECRET_FILE_ENV,
    SPLITS,
    NoSecretError,
    SplitError,
)
from fdi_gym.distributed import RayUnavailableError  # noqa: E402
from leaderboard.board import (  # noqa: E402
    Table,
    build_tables,
    render_html,
    render_markdown,
    render_summary,
    replace_summary,
)
from leaderboard.chunk import official_env_ids, paper_env_ids  # noqa: E402
from leaderboard.engine import BACKENDS, EngineError, execute, opened  # noqa: E402
from leaderboard.prepare import prepare, resolve_submission  # noqa: E402
from leaderboard.records import EvalOptions, PreparedRun  # noqa: E402
from leaderboard.references import (  # noqa: E402
    privileged_reference,
    provenance_markdown,
    references_for,
    withdrawn_rows,
)
from leaderboard.results import default_name, record_keys, summary  # noqa: E402
from leaderboard.sandbox import TIERS, Limits  # noqa: E402
from leaderboard.specs import SpecError  # noqa: E402
from leaderboard.store import Recorded, Store, default_store_path  # noqa: E402
from leaderboard.untrusted import NAME_RULE, check_name, terminal_text  # noqa: E402

#: Exit codes (leaderboard/README.md section 2 and ``--help``). A split skipped by design (the
#: test split without a secret: every user but the operator) is not a failure, and a script
#: can tell the two apart: 1 only when a detector failed.
EXIT_OK, EXIT_FAILED, EXIT_BAD_REQUEST, EXIT_BACKEND, EXIT_SKIPPED = 0, 1, 2, 3, 4
EXIT_CODES_HELP = (
    "exit codes: 0 every run ok; 1 a detector failed (its run is recorded as failed; view "
    "--run: an episode's term differs from the run's); 2 a bad request (the message says what "
    "is wrong and what is allowed); 3 the backend "
    "lost a worker more often than it retries (the runs it hit are not recorded); 4 (submit, "
    "references, ceiling) every run made is ok, but the test split was skipped because no "
    f"test secret is set ({SECRET_ENV} or {SECRET_FILE_ENV}; --public-test runs it on public "
    "seeds)"
)

#: Columns of ``--csv``: the ground truth, the first alarm, every metric's per-episode value.
CSV_FIELDS = (
    "index",
    "seed",
    "scenario",
    "fault_class",
    "fault_name",
    "onset_step",
    "magnitude",
    "first_alarm_step",
    *record_keys(),
)


def _limits(args: argparse.Namespace) -> Limits:
    return Limits(
        step_timeout_s=args.step_timeout,
        load_timeout_s=args.load_timeout,
        run_timeout_s=args.run_timeout,
        memory_mb=args.memory_mb,
        processes=args.processes,
    )


def _add_common(parser: argparse.ArgumentParser, backend: bool = True) -> None:
    """The evaluation options; ``backend``: with ``--backend`` and ``--ray-address`` (not for
    ``show`` and ``view``, which run one batch in process: nothing to schedule)."""
    parser.add_argument(
        "--store",
        type=Path,
        default=None,
        help="SQLite run store (default: $FDI_LEADERBOARD_STORE or "
        "~/.local/share/fdi-gym/leaderboard.sqlite)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="parallel chunks (default: CPU cores); results do not depend on it",
    )
    parser.add_argument(
        "--public-test",
        action="store_true",
        help="run the test split with public seeds when no secret is set (rows marked public)",
    )
    parser.add_argument(
        "--step-timeout",
        type=float,
        default=Limits.step_timeout_s,
        help="seconds per predict() call, per 32 episodes of the batch",
    )
    parser.add_argument(
        "--load-timeout",
        type=float,
        default=Limits.load_timeout_s,
        help="seconds to start and build the detector",
    )
    parser.add_argument(
        "--run-timeout",
        type=float,
        default=Limits.run_timeout_s,
        help="seconds of predict() per detector process, per 32 episodes of its batch",
    )
    parser.add_argument(
        "--memory-mb",
        type=int,
        default=Limits.memory_mb,
        help="memory of the detector's whole process tree (and address space "
        "of each of its processes), MiB",
    )
    parser.add_argument(
        "--processes",
        type=int,
        default=Limits.processes,
        help="most tasks (processes and threads) of the detector's tree",
    )
    parser.add_argument(
        "--tier",
        choices=TIERS,
        default=None,
        help="isolation tier (default: the strongest available; with "
        "--backend ray: on each worker)",
    )
    if backend:
        parser.add_argument(
            "--backend",
            choices=BACKENDS,
            default="local",
            help="where the chunks run: local processes (--jobs) or Ray "
            "tasks (--ray-address); results do not depend on it",
        )
        parser.add_argument(
            "--ray-address",
            default=None,
            help="Ray cluster for --backend ray (default: $RAY_ADDRESS, else a local instance)",
        )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _options(
    args: argparse.Namespace, split: str, store: Path | None, privileged: bool = False
) -> EvalOptions:
    return EvalOptions(
        split=split,
        suite=getattr(args, "suite", "drawn"),
        n_episodes=getattr(args, "episodes", None),
        episode_steps=getattr(args, "episode_steps", None),
        jobs=args.jobs,
        limits=_limits(args),
        tier=args.tier,
        public_test=args.public_test,
        progress=not args.no_progress,
        store_path=str(store) if store else None,
        privileged=privileged,
    )


def write_csv(run: Mapping[str, Any], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for record in run["episodes"]:
            writer.writerow({k: "" if record.get(k) is None else record[k] for k in CSV_FIELDS})


def _backend(args: argparse.Namespace) -> Any:
    """The command's one backend (closed when the command ends)."""
    return opened(args.backend, args.jobs, args.ray_address)


def cmd_evaluate(args: argparse.Namespace) -> int:
    store = args.store
    submission = resolve_submission(args.spec, store)
    name = check_name(default_name(submission) if args.name is None else args.name)
    if store is not None:  # refuse a taken name before spending the evaluation
        Store(store).check_binding(name, submission.sha256, args.replace)
    options = _options(args, args.split, store)
    prepared = prepare(submission, args.env, options)
    with _backend(args) as backend:
        run = next(execute([prepared], [name], backend, options.progress))
    print(summary(run))
    if args.json:  # first: the run is kept even if the store cannot be written
        _write_json(run, args.json)
    if args.csv:
        write_csv(run, args.csv)
    if store is not None:
        recorded = Store(store).record(run, replace=args.replace)
        _report_recorded(recorded, run, store)
        if recorded.requested_name is not None and args.json:  # the name it is stored under
            _write_json(
                {**run, "name": recorded.name, "requested_name": recorded.requested_name}, args.json
            )
    return 0 if run["status"] == "ok" else 1


def _write_json(run: Mapping[str, Any], path: Path) -> None:
    """``evaluate --json``: the records and aggregate at the top, the metadata under "run"."""
    payload = {
        "env_id": run["env_id"],
        "split": run["split"],
        "detector": run["detector"],
        "episodes": run["episodes"],
        "aggregate": run["aggregate"],
        "run": {k: v for k, v in run.items() if k not in ("episodes", "aggregate")},
    }
    path.write_text(json.dumps(payload, indent=1, allow_nan=False))


def _report_recorded(recorded: Recorded, run: Mapping[str, Any], store: Path) -> None:
    """Where the run went; when its name was bound to another submission while it ran (two
    evaluations racing for one new name), says so on stderr: the run is kept under a name of
    its own (:meth:`leaderboard.store.Store.record`), never dropped."""
    if recorded.requested_name is not None:
        print(
            terminal_text(
                f"warning: the name {recorded.requested_name!r} was bound to another submission "
                "while this run was evaluated (another evaluation under the same new name was "
                f"recorded first); this run ({run['env_id']}/{run['split']}) is kept under the "
                f"name {recorded.name!r}, bound to this submission (sha256 "
                f"{run['submission_sha256'][:12]}...)"
            ),
            file=sys.stderr,
        )
    print(
        f"recorded as run {recorded.id} in {store}"
        + (f" as {recorded.name}" if recorded.requested_name is not None else "")
    )


@dataclass(frozen=True)
class Submission:
    """One ``submit`` of a command: every split of ``envs`` for ``spec`` under ``name``;
    ``heading`` is printed before its first run."""

    spec: str
    name: str
    envs: list[str]
    replace: bool
    privileged: bool = False
    heading: str | None = None


@dataclass
class Outcome:
    """What a multi-run command did: whether a run failed, and the splits it skipped by
    design (``env/split``: the test split without a secret)."""

    failed: bool = False
    skipped: list[str] | None = None

    def exit_code(self) -> int:
        """:data:`EXIT_FAILED` if a run failed, else :data:`EXIT_SKIPPED` (after a line on
        stderr saying what was skipped and why) if a split was skipped, else :data:`EXIT_OK`."""
        if self.failed:
            return EXIT_FAILED
        if self.skipped:
            print(
                f"note: every run made is ok; skipped by design: {', '.join(self.skipped)} "
                f"(no test secret: set {SECRET_ENV} or {SECRET_FILE_ENV}, or pass "
                f"--public-test for public seeds); exit code {EXIT_SKIPPED}",
                file=sys.stderr,
            )
            return EXIT_SKIPPED
        return EXIT_OK


def _submit(submissions: list[Submission], args: argparse.Namespace, store: Path) -> Outcome:
    """Every split of every env of every submission into ``store``, in one schedule (all
    chunks of all runs on one backend). Runs are recorded in the order of the submissions,
    envs and splits, one transaction each, as each is done. A test split without a secret is
    skipped (and said so); any other bad split is a bad request, raised before anything runs."""
    prepared: list[PreparedRun] = []
    owners: list[Submission] = []
    outcome = Outcome(skipped=[])
    assert outcome.skipped is not None
    for item in submissions:
        submission = resolve_submission(item.spec, store)  # fail early on a bad spec...
        Store(store).check_binding(
            check_name(item.name), submission.sha256, item.replace
        )  # ...or name
        for env_id in item.envs:
            if item.privileged and privileged_reference(item.spec, env_id) is None:
                # Privilege is the table's to give (issue 21): a guard on the one command
                # that asks for it, against a future caller passing data through.
                raise ValueError(
                    f"{item.spec} is not a privileged reference of leaderboard/"
                    f"references.py for {env_id}: only those run privileged"
                )
            for split in SPLITS:
                try:
                    prepared.append(
                        prepare(submission, env_id, _options(args, split, store, item.privileged))
                    )
                except NoSecretError as exc:
                    print(terminal_text(f"{env_id}/{split}: skipped: {exc}"), file=sys.stderr)
                    outcome.skipped.append(f"{env_id}/{split}")
                    continue
                owners.append(item)
    headed: set[int] = set()
    with _backend(args) as backend:
        runs = execute(prepared, [o.name for o in owners], backend, not args.no_progress)
        for owner, run in zip(owners, runs, strict=True):
            if owner.heading and id(owner) not in headed:
                headed.add(id(owner))
                print(owner.heading, flush=True)
            print(summary(run))
            _report_recorded(Store(store).record(run, replace=owner.replace), run, store)
            print()
            outcome.failed |= run["status"] != "ok"
    return outcome


def _envs(args: argparse.Namespace) -> list[str]:
    """``--env`` (each id once, in the order given) or every official env."""
    return list(dict.fromkeys(args.env)) if args.env else official_env_ids()


def cmd_submit(args: argparse.Namespace) -> int:
    store = args.store or default_store_path()
    return _submit(
        [Submission(args.spec, args.name, _envs(args), args.replace)], args, store
    ).exit_code()


def cmd_references(args: argparse.Namespace) -> int:
    store = args.store or default_store_path()
    # Every official env, and the papers' settings where a reference runs (unranked).
    envs = (
        _envs(args)
        if args.env
        else official_env_ids() + [env_id for env_id in paper_env_ids() if references_for(env_id)]
    )
    # The reference names are the project's: the operator's references command rebinds them
    # to the current code (each such run records what it replaced).
    outcome = _submit(
        [
            Submission(
                reference.spec,
                reference.name,
                [env_id],
                replace=True,
                heading=f"== {reference.name} on {env_id}: {reference.source}",
            )
            for env_id in envs
            for reference in references_for(env_id)
        ],
        args,
        store,
    )
    runs = Store(store).runs()
    markdown = _board_markdown(runs, build_tables(runs, withdrawn_rows()))
    if args.markdown:
        args.markdown.write_text(markdown + "\n")
    print(markdown)
    return outcome.exit_code()  # after the board: its note is the last line


def cmd_ceiling(args: argparse.Namespace) -> int:
    """Run every privileged reference (the ceiling) on every env it supports, dev and test."""
    store = args.store or default_store_path()
    envs = _envs(args)
    if args.only:
        known = sorted({r.name for env_id in envs for r in references_for(env_id, privileged=True)})
        unknown = [name for name in args.only if name not in known]
        if unknown:
            print(
                f"error: --only {' '.join(unknown)}: not a privileged reference of "
                f"{', '.join(envs)}; the registered ones are {', '.join(known) or 'none'}",
                file=sys.stderr,
            )
            return EXIT_BAD_REQUEST
    submissions = [
        Submission(
            reference.spec,
            reference.name,
            [env_id],
            replace=True,
            privileged=True,
            heading=f"== ceiling {reference.name} on {env_id}: {reference.source}",
        )
        for env_id in envs
        for reference in references_for(env_id, privileged=True)
        if not args.only or reference.name in args.only
    ]
    if not submissions:
        print(
            f"no privileged reference is registered for {', '.join(envs)} (leaderboard/"
            "references.py): nothing to compute; the board shows no ceiling",
            file=sys.stderr,
        )
        return EXIT_OK
    return _submit(submissions, args, store).exit_code()


def _pictures(
    built: tuple[list, list], html_path: Path, args: argparse.Namespace, store: Path
) -> dict[int, str]:
    """The per-class picture of every row of every table, next to the board (slow: every
    detector runs again on its worst episodes); run id -> path relative to the board."""
    from leaderboard.viewer import ViewerError, view_run

    folder = html_path.with_name(html_path.stem + "_files")
    folder.mkdir(exist_ok=True)
    pictures = {}
    for table in built[0]:
        for row in table.rows:
            run = row.run
            if run["split"] == "test" and not run["public"]:
                print(
                    f"run {run['id']} ({table.env_id}/{table.split}): no picture: a secret "
                    "split's episodes (their onsets) are not published",
                    file=sys.stderr,
                )
                continue
            path = folder / f"per-class-run-{run['id']}.png"
            try:
                _, notes = view_run(run, path, _options(args, run["split"], store))
            except ViewerError as exc:
                print(
                    f"run {run['id']} ({table.env_id}/{table.split}): no picture: "
                    f"{terminal_text(exc)}",
                    file=sys.stderr,
                )
                continue
            for note in notes:
                print(f"run {run['id']}: {note}", file=sys.stderr)
            pictures[run["id"]] = f"{folder.name}/{path.name}"
    return pictures


def _board_markdown(
    runs: list[dict[str, Any]], built: tuple[list[Table], list[str]] | None = None
) -> str:
    """The Markdown board of ``runs`` followed by the reference rows' provenance (what each is,
    how the learned ones were trained): what ``references`` prints and ``show`` writes."""
    return render_markdown(runs, built) + "\n\n" + provenance_markdown()


def cmd_show(args: argparse.Namespace) -> int:
    if args.pictures and not args.html:  # before anything is written
        print("error: --pictures needs --html (the pictures go next to the page)", file=sys.stderr)
        return 2
    store = args.store or default_store_path()
    runs = Store(store).runs()
    # Once, for every rendering (the bootstrap is the cost).
    built = build_tables(runs, withdrawn_rows())
    markdown = _board_markdown(runs, built)
    if args.markdown:
        args.markdown.write_text(markdown + "\n")
    if args.readme:
        try:
            readme = replace_summary(args.readme.read_text(), render_summary(runs, built))
        except (OSError, ValueError) as exc:
            print(f"error: --readme {args.readme}: {exc}", file=sys.stderr)
            return 2
        args.readme.write_text(readme)
    if args.html:
        pictures = _pictures(built, args.html, args, store) if args.pictures else None
        args.html.write_text(render_html(runs, pictures, built=built))
    if not args.markdown and not args.html and not args.readme:
        print(markdown)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from leaderboard.viewer import ViewerError, load_run, view_episode, view_run

    store = args.store or default_store_path()  # hidden from the detector, as in a run
    episode_args = (args.env, args.scenario, args.seed, args.detector)
    try:
        if args.run is not None:
            if any(a is not None for a in episode_args) or args.html:
                raise ViewerError(
                    "--run draws a run's per-class picture: give it alone "
                    "(--env/--scenario/--seed/--detector/--html are for one "
                    "episode)"
                )
            run = load_run(args.run, store)
            episodes, notes = view_run(run, args.out, _options(args, run["split"], store))
            for note in notes:
                print(f"warning: {note}", file=sys.stderr)
            if run["split"] == "test" and not run.get("public"):
                print(
                    "warning: this picture shows episodes of the secret test split (their "
                    "onsets): do not publish it",
                    file=sys.stderr,
                )
            print(f"wrote {args.out} (the worst-scored episode of each of {len(episodes)} classes)")
            return 1 if notes else 0
        if any(a is None for a in episode_args):
            raise ViewerError("give --run RUN, or all of --env, --scenario, --seed and --detector")
        options = _options(args, "dev", store)
        episode = view_episode(
            args.detector, args.env, args.scenario, args.seed, args.out, args.html, options
        )
    except ViewerError as exc:
        print(f"error: {terminal_text(exc)}", file=sys.stderr)
        return 2
    print(
        f"wrote {args.out}" + (f" and {args.html}" if args.html else "") + f": {episode.title()[2]}"
    )
    return 0


ENV_HELP = (
    "restrict to these envs: --env A B or --env A --env B (default: every official "
    "env, fdi_gym.SPECS)"
)
SPEC_HELP = "the detector: path/to/file.py:factory, package.module:factory or model.zip"
NAME_HELP = f"a name is {NAME_RULE}"
REPLACE_HELP = (
    "operator only: rebind a name taken by another submission to this one (the run "
    "records the identity it replaced)"
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m leaderboard",
        description="Score FDI detectors on held-out episodes.",
        epilog=EXIT_CODES_HELP,
    )
    commands = parser.add_subparsers(dest="command", required=True)

    ev = commands.add_parser(
        "evaluate", help="score one detector on one env and split", epilog=EXIT_CODES_HELP
    )
    ev.add_argument("spec", help=SPEC_HELP)
    ev.add_argument("--env", required=True, help=f"env id, e.g. {official_env_ids()[0]}")
    ev.add_argument(
        "--split",
        choices=SPLITS,
        default="dev",
        help="dev (public seeds) or test (needs the secret, or --public-test)",
    )
    ev.add_argument(
        "--suite",
        choices=("drawn", "named", "paper"),
        default="drawn",
        help="drawn (official), named (every named scenario), paper (table cells)",
    )
    ev.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="number of episodes (default: the split's official count)",
    )
    ev.add_argument(
        "--episode-steps",
        type=int,
        default=None,
        help="NOT OFFICIAL: shorter episodes, for tests and quick looks",
    )
    ev.add_argument(
        "--name", default=None, help="name of the row (default: from the spec); " + NAME_HELP
    )
    ev.add_argument("--replace", action="store_true", help=REPLACE_HELP)
    ev.add_argument("--json", type=Path, default=None, help="write the records as JSON")
    ev.add_argument("--csv", type=Path, default=None, help="write the records as CSV")
    _add_common(ev)
    ev.set_defaults(func=cmd_evaluate)

    sub = commands.add_parser(
        "submit", help="every official env and split, into the store", epilog=EXIT_CODES_HELP
    )
    sub.add_argument("spec", help=SPEC_HELP)
    sub.add_argument("--name", required=True, help=NAME_HELP)
    sub.add_argument("--replace", action="store_true", help=REPLACE_HELP)
    sub.add_argument(
        "--env", action="extend", nargs="+", default=None, metavar="ENV_ID", help=ENV_HELP
    )
    _add_common(sub)
    sub.set_defaults(func=cmd_submit)

    refs = commands.add_parser(
        "references",
        help="submit every ordinary reference detector, then print the "
        "board (the ceiling: see 'ceiling')",
        epilog=EXIT_CODES_HELP,
    )
    refs.add_argument(
        "--env", action="extend", nargs="+", default=None, metavar="ENV_ID", help=ENV_HELP
    )
    refs.add_argument(
        "--markdown",
        type=Path,
        default=None,
        help="also write the board as Markdown (e.g. LEADERBOARD.md)",
    )
    _add_common(refs)
    refs.set_defaults(func=cmd_references)

    ceiling = commands.add_parser(
        "ceiling",
        help="run the privileged references (the board's ceiling) into the store; "
        "rerun whenever a plant changes",
        epilog=EXIT_CODES_HELP,
    )
    ceiling.add_argument(
        "--env", action="extend", nargs="+", default=None, metavar="ENV_ID", help=ENV_HELP
    )
    ceiling.add_argument(
        "--only",
        action="extend",
        nargs="+",
        default=None,
        metavar="NAME",
        help="run only these privileged references (default: every one)",
    )
    _add_common(ceiling)
    ceiling.set_defaults(func=cmd_ceiling)

    show = commands.add_parser("show", help="render the board", epilog=EXIT_CODES_HELP)
    show.add_argument(
        "--markdown",
        type=Path,
        default=None,
        help="write the board as Markdown to this file (e.g. LEADERBOARD.md); "
        "without --markdown, --html and --readme it goes to stdout",
    )
    show.add_argument(
        "--html",
        type=Path,
        default=None,
        help="write the board as one self-contained HTML page (plots, sortable "
        "tables, per-class views) to this file",
    )
    show.add_argument(
        "--readme",
        type=Path,
        default=None,
        help="rewrite the board summary block of this file (README.md: the "
        "lines between its board-summary markers)",
    )
    show.add_argument(
        "--pictures",
        action="store_true",
        help="with --html: also draw every row's per-class picture into "
        "HTML_files/ next to the page (slow: runs each detector again on "
        "its worst episodes, see 'view')",
    )
    _add_common(show, backend=False)
    show.set_defaults(func=cmd_show)

    view = commands.add_parser(
        "view",
        help="draw a detector's decisions on an episode (--env/--scenario/--seed/"
        "--detector), or a run's worst-scored episode of each class (--run)",
        epilog=EXIT_CODES_HELP,
    )
    view.add_argument(
        "--run",
        default=None,
        help="a run: a JSON file of 'evaluate --json' or a run id of the store",
    )
    view.add_argument("--env", default=None, help="env id (with --scenario, --seed, --detector)")
    view.add_argument("--scenario", default=None, help="a named scenario of the env")
    view.add_argument("--seed", type=int, default=None, help="the episode's seed, int >= 0")
    view.add_argument(
        "--detector",
        default=None,
        help="path/to/file.py:factory, package.module:factory or model.zip "
        "(runs sandboxed, as in an evaluation)",
    )
    view.add_argument(
        "--episode-steps",
        type=int,
        default=None,
        help="shorter episodes (with --env), as evaluate's",
    )
    view.add_argument("--out", type=Path, required=True, help="the PNG to write")
    view.add_argument(
        "--html",
        type=Path,
        default=None,
        help="also an interactive self-contained page (with --env)",
    )
    _add_common(view, backend=False)
    view.set_defaults(func=cmd_view)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (SpecError, SplitError, ValueError, RayUnavailableError) as exc:
        print(terminal_text(f"error: {exc}"), file=sys.stderr)
        return EXIT_BAD_REQUEST
    except EngineError as exc:
        print(terminal_text(f"error: {exc}"), file=sys.stderr)
        return EXIT_BACKEND


if __name__ == "__main__":
    sys.exit(main())
