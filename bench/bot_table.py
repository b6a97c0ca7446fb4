"""Per-level results of the BabyAI bot: Minigrid's `BabyAIBot` vs ours (faithful and fixed) on the
same seeds, with a check that the faithful bot played every episode action for action like
Minigrid's. Writes the table to docs/bot.md (between the markers) and prints it.

    .venv/bin/python bench/bot_table.py --seeds 1000 --workers 2
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

BEGIN, END = "<!-- bot-table:begin -->", "<!-- bot-table:end -->"


def run_level(level_id: str, seeds: int) -> dict:
    from minigrid_bot import minigrid_env, quiet_reset, run_bot

    import nlgoals_rs

    mg, ours, fixed = (
        minigrid_env(level_id),
        nlgoals_rs.make(level_id, seed=0),
        nlgoals_rs.make(level_id, seed=0),
    )
    fixed.bot_mode = "fixed"
    row = {"level": level_id, "seeds": seeds, "mismatches": [], "mg_fail": {}, "ours_fail": {}, "fixed_fail": {}}
    for key in ("mg", "ours", "fixed"):
        row[key + "_wins"], row[key + "_steps"], row[key + "_s"] = 0, 0, 0.0
    for seed in range(seeds):
        quiet_reset(mg, seed)
        t = time.perf_counter()
        ref = run_bot(mg)
        row["mg_s"] += time.perf_counter() - t
        for key, env in (("ours", ours), ("fixed", fixed)):
            env.reset(seed=seed)
            t = time.perf_counter()
            r = env.solve()
            row[key + "_s"] += time.perf_counter() - t
            if r["success"]:
                row[key + "_wins"] += 1
                row[key + "_steps"] += len(r["actions"])
            else:
                why = r["error_kind"] or ("truncated" if r["truncated"] else "verifier failure")
                row[key + "_fail"][why] = row[key + "_fail"].get(why, 0) + 1
            if key == "ours":
                same = list(r["actions"]) == ref.actions and (r["error"] is None) == (ref.failure is None)
                if not same:
                    row["mismatches"].append(seed)
        if ref.success:
            row["mg_wins"] += 1
            row["mg_steps"] += len(ref.actions)
        else:
            why = ref.failure or ("truncated" if ref.truncated else "verifier failure")
            row["mg_fail"][why] = row["mg_fail"].get(why, 0) + 1
    return row


def fmt_fails(d: dict) -> str:
    return ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(d.items()))


def outcomes(r: dict) -> str:
    if not r["mg_fail"] and not r["ours_fail"]:
        return ""
    return f"{fmt_fails(r['mg_fail']) or '-'}; {fmt_fails(r['ours_fail']) or '-'}"


def mean(steps: int, wins: int) -> str:
    return f"{steps / wins:.1f}" if wins else "-"


def table(rows: list[dict]) -> str:
    lines = [
        "| level | Minigrid bot: success | ours (faithful) | identical episodes | mean steps Minigrid / ours "
        "| other outcomes (Minigrid; ours) | ours (fixed) | fixed: other outcomes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        n = r["seeds"]
        lines.append(
            f"| {r['level'].removeprefix('BabyAI-')} | {r['mg_wins']}/{n} | {r['ours_wins']}/{n} "
            f"| {n - len(r['mismatches'])}/{n} | {mean(r['mg_steps'], r['mg_wins'])} / "
            f"{mean(r['ours_steps'], r['ours_wins'])} | {outcomes(r)} "
            f"| {r['fixed_wins']}/{n} | {fmt_fails(r['fixed_fail'])} |"
        )
    return "\n".join(lines)


def main() -> None:
    import nlgoals_rs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--levels", nargs="*", default=None)
    ap.add_argument("--write", action="store_true", help="update the table in docs/bot.md")
    args = ap.parse_args()
    levels = args.levels or nlgoals_rs.level_ids("minigrid")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = []
        for row in pool.map(run_level, levels, [args.seeds] * len(levels)):
            rows.append(row)
            bad = row["mismatches"]
            print(f"{row['level']}: Minigrid {row['mg_wins']}, ours {row['ours_wins']}, fixed {row['fixed_wins']}"
                  f" / {row['seeds']}; mismatched seeds {bad[:10]}", flush=True)  # fmt: skip
    text = table(rows)
    total_bad = sum(len(r["mismatches"]) for r in rows)
    summary = (
        f"{len(rows)} levels x {args.seeds} seeds: {total_bad} episodes differ from Minigrid's bot "
        f"({time.perf_counter() - t0:.0f} s with {args.workers} workers)."
    )
    print(text)
    print(summary)
    if args.write:
        doc = ROOT / "docs" / "bot.md"
        body = doc.read_text()
        new = f"{BEGIN}\n{summary}\n\n{text}\n{END}"
        body = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: new, body, flags=re.S)
        doc.write_text(body)
    if total_bad:
        sys.exit(1)


if __name__ == "__main__":
    main()
