"""The two example scripts `cycle-runner export` writes beside the .ssp: each runs the
archive alone in one engine (no cycle-runner needed) and writes the plant's joint angles
to a CSV file. They are plain text here so the export folder carries them as they are."""

LIBCOSIM = '''\
"""Run an exported assembly cycle (.ssp) in libcosim (pip install libcosimpy).

    python run_libcosim.py CYCLE.ssp --out q_libcosim.csv

libcosim reads the .ssp itself: the FMUs, the connections, the parameter set and the
fixed step (the default experiment's com.opensimulationplatform annotation). Its fixed-step
algorithm is Jacobi: every FMU steps from t_k on the others' outputs at t_k. The plant's
joint angles q[i] after every step go to the CSV file: time, q[1], ..., q[n].
"""
import argparse
import csv
import xml.etree.ElementTree as ET
import zipfile

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

log_output_level(CosimLogLevel.WARNING)

p = argparse.ArgumentParser(description="run an exported .ssp in libcosim")
p.add_argument("ssp")
p.add_argument("--out", default="q_libcosim.csv")
args = p.parse_args()

with zipfile.ZipFile(args.ssp) as z:
    ssd = ET.fromstring(z.read("SystemStructure.ssd"))
ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
experiment = ssd.find("ssd:DefaultExperiment", ns)
step = float(experiment.find(".//osp:FixedStepAlgorithm", ns).get("baseStepSize"))
step_ns = round(step * 1e9)
steps = round(float(experiment.get("stopTime")) * 1e9 / step_ns)

execution = CosimExecution.from_ssp_file(args.ssp, step_ns)
observer = CosimObserver.create_last_value()
execution.add_observer(observer)
plant = execution.slave_index_from_instance_name("plant")
q = sorted(((v.name.decode(), v.reference) for v in execution.slave_variables(plant)
            if v.name.decode().startswith("q[")), key=lambda nv: int(nv[0][2:-1]))
vrs = [vr for _, vr in q]
with open(args.out, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["time"] + [name for name, _ in q])
    for k in range(1, steps + 1):
        if not execution.step(1):
            raise SystemExit(f"libcosim step {k} failed")
        w.writerow([repr(k * step_ns / 1e9)] + [repr(x) for x in observer.last_real_values(plant, vrs)])
print(f"{steps} steps of {step} s: {args.out}")
'''

ECOS = '''\
"""Run an exported assembly cycle (.ssp) in Ecos (pip install ecospy).

    python run_ecos.py CYCLE.ssp --out q_ecos.csv

Ecos reads the .ssp itself: the FMUs, the connections and the parameter set "scenario"
(applied at initialisation). Its fixed-step algorithm is Jacobi: every FMU steps from t_k
on the others' outputs at t_k. The step comes from the default experiment's annotation.
The plant's joint angles q[i] after every step go to the CSV file: time, q[1], ..., q[n].
"""
import argparse
import csv
import xml.etree.ElementTree as ET
import zipfile

from ecospy import EcosSimulation

p = argparse.ArgumentParser(description="run an exported .ssp in Ecos")
p.add_argument("ssp")
p.add_argument("--out", default="q_ecos.csv")
args = p.parse_args()

with zipfile.ZipFile(args.ssp) as z:
    ssd = ET.fromstring(z.read("SystemStructure.ssd"))
ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
experiment = ssd.find("ssd:DefaultExperiment", ns)
step = float(experiment.find(".//osp:FixedStepAlgorithm", ns).get("baseStepSize"))
stop = float(experiment.get("stopTime"))
steps = round(stop / step)
names = sorted({c.get("startConnector") for c in ssd.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}Connection")
                if c.get("startElement") == "plant" and c.get("startConnector").startswith("q[")},
               key=lambda s: int(s[2:-1]))

with EcosSimulation(step_size=step, ssp_path=args.ssp) as sim:
    if not sim.init(0.0, "scenario"):
        raise SystemExit("Ecos initialisation failed")
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + names)
        for k in range(1, steps + 1):
            t = sim.step(1)
            w.writerow([repr(t)] + [repr(sim.get_real(f"plant::{name}")) for name in names])
    sim.terminate()
print(f"{steps} steps of {step} s: {args.out}")
'''
