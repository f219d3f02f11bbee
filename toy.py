import json, pathlib, sys, yaml
p = yaml.safe_load(open("params.yaml")); name = sys.argv[1]
open("runs.log", "a").write(name + "\n")
out = pathlib.Path("data/raw/summary.json" if name == "generate" else "data/report/x.json")
out.parent.mkdir(parents=True, exist_ok=True); out.write_text(json.dumps(p["train"]["iterations"]))
