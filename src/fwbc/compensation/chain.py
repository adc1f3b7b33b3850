"""The 200 Hz compensation chain: estimator → descriptor + DLS projection → generator → shaper.

`CompensationChain.step(sample, u_nom)` returns the command for the WBC. The load comes from an
estimator (HSR-Force by default) or, for the `gt` reference mode, from ground truth passed in.
`chain_inputs_batch(stream, …)` is the batch twin used to build training data; a test proves the
streaming chain and the batch twin agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwbc.compensation.generator import Generator, PostureReference, generator_inputs
from fwbc.compensation.shaper import Shaper, ShaperConfig, ShaperOutput, inputs_valid, posture_within_envelope
from fwbc.data.checkpoint import shipped
from fwbc.interaction import ContactDescriptor, WrenchProjector, contact_descriptor_batch
from fwbc.robot.interface import ProprioSample


@dataclass
class ChainOutput:
    u_exec: np.ndarray
    residual: np.ndarray
    proposal: np.ndarray
    wrench_body: np.ndarray
    shaped: ShaperOutput


class CompensationChain:
    def __init__(self, generator: Generator, estimator=None, shaper_cfg: ShaperConfig | None = None):
        self.gen = generator
        self.est = estimator
        self.proj = WrenchProjector()
        self.desc = ContactDescriptor()
        self.posture = PostureReference(generator.net.cfg)
        self.shaper = Shaper(shaper_cfg)

    @classmethod
    def shipped(cls) -> CompensationChain:
        from fwbc.estimation.hsr_force import HSRForce

        return cls(Generator.load(shipped("generator")), HSRForce.load(shipped("hsr_force")))

    def reset(self) -> None:
        if self.est is not None:
            self.est.reset()
        self.desc.reset()
        self.posture.reset()
        self.shaper.reset()

    def step(self, s: ProprioSample, u_nom: np.ndarray, tau_ext_override: np.ndarray | None = None) -> ChainOutput:
        """Estimate (or take the given load) and compensate, for a caller without its own estimator."""
        if tau_ext_override is not None:
            tau, valid = np.asarray(tau_ext_override, dtype=np.float64), True
        else:
            o = self.est.step(s)
            tau, valid = o.tau_ext_nm, o.valid
        return self.step_estimate(s, u_nom, tau, valid, 0.0)

    def step_estimate(
        self,
        s: ProprioSample,
        u_nom: np.ndarray,
        tau_ext_nm: np.ndarray,
        valid: bool,
        estimate_age_s: float,
        t_now_s: float | None = None,
    ) -> ChainOutput:
        """Compensate from an estimate made elsewhere (the runtime runs the estimator once per tick).
        `estimate_age_s`: now minus the time of the sample the estimate was made from; the shaper
        gates a stale one. An invalid estimate gates the target to zero (reached along the slew limit).
        `t_now_s`: the loop's clock, which paces the shaper's filter and slew limit (default: the
        sample's time; late, repeated or reordered samples must not stretch a tick)."""
        tau = np.asarray(tau_ext_nm, dtype=np.float64)
        valid = bool(valid) and tau.shape == (6,) and bool(np.all(np.isfinite(tau)))
        d, d_ok = self.desc.step(tau) if valid else (np.array([math.nan, math.nan]), False)
        _, w_body, _ = self.proj.step(s.arm_q, tau) if valid else (None, np.full(6, np.nan), None)
        dev = self.posture.step(s.imu_quat_wxyz, s.imu_gyro, float(d[0]) if d_ok else math.inf)
        ok = valid and d_ok and inputs_valid(self.shaper.cfg, w_body, dev[:2], dev[2:])
        posture_ok = posture_within_envelope(self.shaper.cfg, dev[:2])
        if ok and posture_ok:
            x, cues = generator_inputs(w_body, dev, np.nan_to_num(np.asarray(u_nom, float)), s.gripper_q, d)
            proposal = self.gen(x[0], cues[0])
        else:
            proposal = np.zeros(3)
        t = s.t_s if t_now_s is None else t_now_s
        shaped = self.shaper.step(t, proposal, u_nom, estimate_age_s, ok, posture_ok)
        return ChainOutput(shaped.u_exec, shaped.residual, proposal, w_body, shaped)


def chain_inputs_batch(st: dict[str, np.ndarray], tau_ext: np.ndarray, contact_strength_nm: float = 1.0):
    """Batch twin of the chain's generator inputs for one episode: (x (T, 14), cues (T, 3), ok (T,))."""
    from fwbc.compensation.generator import GeneratorConfig

    d, d_ok = contact_descriptor_batch(tau_ext, st["episode"])
    _, w_body = WrenchProjector().batch(st["arm_q"], tau_ext)
    posture = PostureReference(GeneratorConfig(contact_strength_nm=contact_strength_nm))
    dev = np.array(
        [
            posture.step(quat_wxyz, gyro, float(s) if ok else math.inf)
            for quat_wxyz, gyro, s, ok in zip(st["imu_quat_wxyz"], st["imu_gyro"], d[:, 0], d_ok, strict=True)
        ]
    )
    x, cues = generator_inputs(w_body, dev, st["base_cmd_nom"], st["gripper_q"], d)
    ok = d_ok & np.all(np.isfinite(x), axis=1)
    return x, cues, ok
