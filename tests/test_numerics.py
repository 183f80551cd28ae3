"""MKL's compatible mode: asked for before torch computes, read back, and the caveat otherwise.

Each case runs in a fresh interpreter: MKL fixes its mode at its first call, for the process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from classifiers.numerics import COMPATIBLE, VARIABLE, caveat, mkl_mode

PRODUCT = """
import hashlib, torch
torch.manual_seed(0); torch.set_num_threads(1)
a, b = torch.randn(37, 129), torch.randn(129, 61)
bits = hashlib.sha1((a @ b).numpy().tobytes()).hexdigest()
"""


def python(code: str, **env: str) -> dict:
    environ = {k: v for k, v in os.environ.items() if k != VARIABLE} | env
    done = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                          text=True, check=True)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


needs_getter = pytest.mark.skipif(mkl_mode() is None, reason="torch's build exports no MKL mode")


@needs_getter
def test_the_mode_asked_for_holds_for_the_process_and_the_variable_is_restored():
    asked = python(
        "import json, os\nfrom classifiers.numerics import compatible_mkl\n"
        "mode = compatible_mkl()\n" + PRODUCT
        + f"print(json.dumps({{'mode': mode, 'bits': bits, 'env': os.environ.get('{VARIABLE}')}}))"
    )  # fmt: skip
    assert asked["mode"] == COMPATIBLE and asked["env"] is None
    # the products after it are those of a process started in the compatible mode
    started = python("import json\n" + PRODUCT + "print(json.dumps({'bits': bits}))",
                     **{VARIABLE: COMPATIBLE})  # fmt: skip
    assert asked["bits"] == started["bits"]


@needs_getter
def test_a_process_that_computed_first_or_chose_its_mode_keeps_it_and_is_told():
    late = python(
        "import json\n" + PRODUCT + "from classifiers.numerics import caveat, compatible_mkl\n"
        "mode = compatible_mkl()\nprint(json.dumps({'mode': mode, 'caveat': caveat(mode)}))"
    )
    assert late["mode"] != COMPATIBLE
    assert f"mode {late['mode']}, not {COMPATIBLE}" in late["caveat"]
    assert f"set {VARIABLE}={COMPATIBLE} before Python starts" in late["caveat"]
    chosen = python(
        "import json\nfrom classifiers.numerics import compatible_mkl\n"
        "print(json.dumps({'mode': compatible_mkl()}))", **{VARIABLE: "AUTO"}
    )  # fmt: skip
    assert chosen["mode"] == "AUTO"


def test_the_compatible_mode_needs_no_caveat():
    assert caveat(COMPATIBLE) is None
    assert "mode None" in caveat(None)
