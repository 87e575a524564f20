"""Compact tables (fault cost per window, ANEES) from a `dgcc reproduce` output dir.

Usage: python3 tools/results/compact_tables.py REPORT_DIR > docs/results/summary_tables.md
"""
import csv, sys, os
root = sys.argv[1]
ALGOS = ["s-ekf","d-ekf","d-akf","dcc-akf","dg-akf","vbakf","mcc-ekf","dgcc-akf","dgcc-robust"]
FAM = {"exp1-faults": {"uu-fault":[2],"ub-fault":[2],"concurrent":[2]},
       "faults-ref": {"f-ref":[2]},
       "faults-multi": {"f-2st":[0],"f-uu":[1]},
       "faults-nlos": {"f-nlos":[1],"f-link":[0,2]}}
def rows(p):
    with open(p) as f: return list(csv.DictReader(f))
out = []
out.append("| family, window | UAVs | " + " | ".join(ALGOS) + " | clairvoyant D-EKF | target max(1.15, 1.1 x clairvoyant) |")
out.append("|---|---|" + "---|"*(len(ALGOS)+2))
for fam, wins in FAM.items():
    fc = rows(os.path.join(root, fam, "fault_cost.csv"))
    for w, faulted in wins.items():
        for label, sel in [("faulted", lambda u: u in faulted), ("others (worst)", lambda u: u not in faulted)]:
            cells=[]; clair=[]
            for a in ALGOS:
                v=[float(r["fault_cost"]) for r in fc if r["algo"]==a and r["period"]==w and r["uav"]!="all" and sel(int(r["uav"]))]
                cells.append(max(v) if v else None)
            cl=[float(r["clairvoyant_cost"]) for r in fc if r["algo"]=="d-ekf" and r["period"]==w and r["uav"]!="all" and sel(int(r["uav"])) and r["clairvoyant_cost"]]
            c = max(cl) if cl else None
            tgt = max(1.15, 1.1*c) if c else None
            def fmt(x):
                if x is None: return "-"
                s=f"{x:.2f}"
                return f"**{s}**" if tgt and x<=tgt else s
            uavs = ",".join(f"UAV{u+1}" for u in faulted) if label=="faulted" else "others"
            out.append(f"| {fam} {w} | {uavs} | " + " | ".join(fmt(x) for x in cells) + f" | {c:.2f} | {tgt:.2f} |")
print("### Fault cost (bold: meets dgcc-robust's target)\n"); print("\n".join(out))
# ANEES
print("\n### ANEES, UAVs pooled (band in the header)\n")
scen = ["exp1","exp2","exp3","exp4","exp1-faults","faults-ref","faults-multi","faults-nlos"]
print("| scenario, period | band | " + " | ".join(ALGOS) + " |"); print("|---|---|" + "---|"*len(ALGOS))
for s in scen:
    cr = rows(os.path.join(root, s, "consistency.csv"))
    periods = ["post-convergence"] if s.startswith("exp") and s!="exp1-faults" else ["normal"] + list(FAM.get(s,{}).keys())
    for p in periods:
        cells=[]; band=None
        for a in ALGOS:
            r=[x for x in cr if x["algo"]==a and x["period"]==p and x["uav"]=="all"]
            if not r: cells.append("-"); continue
            r=r[0]; an=float(r["anees"]); lo=float(r["anees_lo95"]); hi=float(r["anees_hi95"]); band=(lo,hi)
            t=f"{an:.2f}" if an<100 else f"{an:.0f}"
            cells.append(f"**{t}**" if an>hi else (f"_{t}_" if an<lo else t))
        print(f"| {s} {p} | [{band[0]:.2f}, {band[1]:.2f}] | " + " | ".join(cells) + " |")
