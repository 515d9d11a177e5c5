"""Flight analysis and plots from tlogs, optionally against a Plan.

`mavplan.report.build.build_report(tlog, out_dir, plan_path)` is the entry point; the pieces are
`flight` (facts from the log), `summary` (JSON-ready figures), `plots` (PNG), `markdown`,
`plan_compare` (planned against flown) and `measures` (tracking error, miss distance, energy;
also used by `mavplan fly`).
"""
