"""The machine fingerprint every training run's provenance carries (quadgen.utils.machine)."""

import torch

from quadgen.utils import machine


def test_cpuinfo_model_and_isa_flags_are_read(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13 64-Core Processor\n"
                    "flags\t\t: fpu sse4_2 avx avx2 fma f16c bmi2\n\nprocessor\t: 1\nmodel name\t: other\n")
    model, flags = machine._cpuinfo(str(info))
    assert model == "AMD EPYC 7B13 64-Core Processor"
    assert {"avx2", "fma"} <= flags and "avx512f" not in flags
    assert machine._cpuinfo(str(tmp_path / "missing")) == ("", set())


def test_fingerprint_records_kernels_builds_threads_and_overrides(monkeypatch, tmp_path):
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", "AVX2")
    monkeypatch.delenv("MKL_CBWR", raising=False)
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        f = machine.machine_fingerprint(mujoco_threads=3)
    finally:
        torch.set_num_threads(before)
    assert f["torch_threads"] == "1" and f["mujoco_threads"] == "3"
    assert f["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert f["torch_version"] == torch.__version__ and f["mujoco_version"]
    assert f["env.ONEDNN_MAX_CPU_ISA"] == "AVX2" and "env.MKL_CBWR" not in f
    # the BLAS and oneDNN lines are torch's own build description
    assert f["blas"] in torch.__config__.show() or f["blas"].startswith("BLAS_INFO")
    # exact str (not torch's TorchVersion): the fingerprint goes into checkpoints loaded with weights_only=True
    assert all(type(v) is str for v in f.values())
    path = tmp_path / "ckpt.pt"
    torch.save({"quadgen": {"machine": f}}, path)
    assert torch.load(path, weights_only=True)["quadgen"]["machine"] == f
    assert "mujoco_threads" not in machine.machine_fingerprint()
    line = machine.machine_summary(f)
    assert f["cpu_model"] in line and "1 torch threads" in line and "3 MuJoCo threads" in line
    assert "ONEDNN_MAX_CPU_ISA=AVX2" in line
