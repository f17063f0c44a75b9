"""The machine recorded next to measured figures (loat_graph.host)."""

import json

import torch

from loat_graph.host import cpu_model, host_info


def test_cpu_model_read_from_cpuinfo_or_fallback(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Some CPU @ 2.0GHz\nflags\t: avx2\n")
    assert cpu_model(info) == "Some CPU @ 2.0GHz"
    info.write_text("processor\t: 0\nmodel name\t:\n")  # empty: fall back, never ""
    assert cpu_model(info) != ""
    assert cpu_model(tmp_path / "missing") != ""


def test_host_info_is_plain_json_with_torch_kernels():
    host = host_info()
    assert json.loads(json.dumps(host)) == host
    assert host["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert host["torch_threads"] == torch.get_num_threads()
    assert {"python", "machine", "cpus", "cpu_model", "torch"} <= set(host)
