"""
Validation against a measured leaf (LOPEX93 corn)
=================================================

ABM-U's corn leaf ``corn-0141`` (the reference program's sample file) against the
LOPEX93 spectra measured for it, 400-2500 nm, with the spectrophotometer's disk
emitter and with a collimated beam. This runs the command line's ``phyllo
validate`` (the same numbers as ``phyllo validate --out DIR``) with 20,000 rays per
wavelength instead of its default 10^5, and draws its JSON with
:func:`phyllo.plot.plot_validation`.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import phyllo.plot

# The `phyllo` command beside this interpreter (a virtual environment's bin/).
here = os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]])
phyllo_cli = shutil.which("phyllo", path=here)

with tempfile.TemporaryDirectory() as out:
    subprocess.run(
        [phyllo_cli, "validate", "--out", out, "--rays", "20000", "--no-plot"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    data = json.loads(Path(out, "abm-validation.json").read_text())
    report = Path(out, "abm-validation.md").read_text()

phyllo.plot.plot_validation(data)
plt.show()

# %%
# The RMS differences of the model from the measurement, per spectral region
# (``abm-validation.md``):
print(report[report.find("|") :].split("\n\n")[0])
