"""Fused inference of the in-between sampler and the CMoE decoder (one transition, no autograd).

:class:`FusedRollout` is the fast path of :class:`quadgen.stages.generate.Generator` and of the RSMT
baseline (:class:`quadgen.baselines.rsmt.RSMTModel`): the autoregressive loop of
:meth:`quadgen.models.sampler.InBetweenSampler.rollout` (RSMT, Song et al. 2023, with the
paper's CMoE decoder) with the same mathematics in fewer, larger operations.
"""

from __future__ import annotations

from collections.abc import Callable

import math

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.models.sampler import PLU, tta_encoding

def _heading_cs(s: Tensor) -> tuple[Tensor, Tensor]:
    """cos / sin (B, 1) of the heading of states (B, 21), as :func:`state.heading_of`."""
    yaw = torch.atan2(s[:, 4:5], s[:, 3:4])
    return torch.cos(yaw), torch.sin(yaw)


def _rotate_rows(x9: Tensor, c: Tensor, sn: Tensor) -> Tensor:
    """Rotate the three 3-vectors of (..., B, 9) about z by the angle with cos ``c`` / sin ``sn`` (B, 1)."""
    v = x9.unflatten(-1, (3, 3))
    X, Y = v[..., 0], v[..., 1]
    return torch.stack([c * X - sn * Y, sn * X + c * Y, v[..., 2]], dim=-1).flatten(-2)


class FusedRollout:
    """Inference-only form of ``Sampler.step`` + ``CMoEDecoder.decode`` with fewer, larger operations.

    Same mathematics as the modules (checked against
    :meth:`quadgen.stages.generate.Generator.reference_rollout` by the tests), rearranged:

    * the heading frame of s^t is computed once per frame and shared by
      the sampler's relative states and the decoder's ``apply_delta``;
    * input normalisers are folded into the first layer weights and output
      de-normalisers into the last layer (``W' = W / std``, ...);
    * the three sampler encoders run as one batched ``baddbmm``; the LSTM
      cell as one GEMM on ``[x, h]``; the constant style inputs and the
      time-to-arrival codes are precomputed per call;
    * the blended expert layers are one GEMM over all experts
      (``x @ [W_1 .. W_K]``) followed by a ``bmm`` with the gate -- exactly
      ``x W(g) + b(g)`` without materialising ``W(g)`` per sample;
    * PLU is evaluated as ``clamp(x) + a (x - clamp(x))``.

    Built from trained modules; rebuild it after changing their weights.
    """

    def __init__(self, sampler, cmoe) -> None:
        self.cfg = sampler.cfg
        self.sampler_ref, self.cmoe_ref = sampler, cmoe
        with torch.no_grad():
            encs = (sampler.state_encoder, sampler.offset_encoder, sampler.target_encoder)
            norms = (sampler.state_norm, sampler.offset_norm, sampler.target_norm)
            w1, b1 = [], []
            for enc, nm in zip(encs, norms):
                W, b = enc[0].weight, enc[0].bias
                w1.append((W / nm.std).t())
                b1.append(b - W @ (nm.mean / nm.std))
            self.enc_w1 = torch.stack(w1).contiguous()  # (3, D, H)
            self.enc_b1 = torch.stack(b1).unsqueeze(1)  # (3, 1, H)
            self.enc_w2 = torch.stack([e[2].weight.t() for e in encs]).contiguous()  # (3, H, E)
            self.enc_b2 = torch.stack([e[2].bias for e in encs]).unsqueeze(1)
            act = encs[0][1]
            self.plu = (act.alpha, act.c) if isinstance(act, PLU) and 0.0 < act.alpha <= 1.0 else None
            self.act = act
            lstm = sampler.lstm
            E3 = 3 * self.cfg.embedding_dim
            self.hidden = lstm.hidden_size
            self.lstm_w = torch.cat([lstm.weight_ih[:, :E3], lstm.weight_hh], dim=1).t().contiguous()
            self.lstm_w_style = lstm.weight_ih[:, E3:].t().contiguous()
            self.lstm_b = lstm.bias_ih + lstm.bias_hh
            lins = [m for m in sampler.decoder if isinstance(m, torch.nn.Linear)]
            n_hp = self.hidden + 2 * self.cfg.phase_channels
            self.dec_w0 = lins[0].weight[:, :n_hp].t().contiguous()
            self.dec_w0_style = lins[0].weight[:, n_hp:].t().contiguous()
            self.dec_b0 = lins[0].bias.clone()
            self.dec_mid = [(l.weight.t().contiguous(), l.bias.clone()) for l in lins[1:-1]]
            W, b = lins[-1].weight.clone(), lins[-1].bias.clone()
            V = self.cfg.velocity_dim
            vn = sampler.velocity_norm
            W[-V:] *= vn.std.unsqueeze(1)
            b[-V:] = b[-V:] * vn.std + vn.mean
            self.dec_first_act = len(lins) > 1
            if len(lins) == 1:  # no hidden layer: the first layer is also the last
                self.dec_w0 = W[:, :n_hp].t().contiguous()
                self.dec_w0_style = W[:, n_hp:].t().contiguous()
                self.dec_b0 = b
                self.dec_last = None
            else:
                self.dec_last = (W.t().contiguous(), b)
            self.out_sizes = sampler.out_sizes
            # ---- CMoE experts
            d, v = cmoe.cfg.state_dim, cmoe.cfg.velocity_dim
            in_mean = torch.cat([cmoe.state_norm.mean, cmoe.velocity_norm.mean])
            in_std = torch.cat([cmoe.state_norm.std, cmoe.velocity_norm.std])
            self.experts = []
            layers = list(cmoe.experts.layers)
            for i, layer in enumerate(layers):
                W, b = layer.weight.clone(), layer.bias.clone()  # (K, in, out), (K, out)
                if i == 0:
                    shift = torch.einsum("i,kio->ko", in_mean / in_std, W[:, :d + v])
                    W[:, :d + v] = W[:, :d + v] / in_std.view(1, -1, 1)
                    b = b - shift
                if i == len(layers) - 1:
                    dn = cmoe.delta_norm
                    W = W * dn.std.view(1, 1, -1)
                    b = b * dn.std + dn.mean
                K, n_in, n_out = W.shape
                self.experts.append((W.permute(1, 0, 2).reshape(n_in, K * n_out).contiguous(), b.reshape(K * n_out),
                                     K, n_out))
            self.latent_every_layer = cmoe.experts.latent_every_layer
            self.gate = cmoe.gate
            self.gate_uses_latent = cmoe.cfg.gate_uses_latent

    def _act(self, x: Tensor) -> Tensor:
        if self.plu is None:
            return self.act(x)
        a, c = self.plu
        y = x.clamp(-c, c)
        return y + a * (x - y)

    def _tta_table(self, values: list[float], like: Tensor) -> Tensor:
        t = torch.tensor(values, dtype=like.dtype, device=like.device)
        if self.cfg.max_tta is not None:
            t = t.clamp(max=self.cfg.max_tta)
        return tta_encoding(t, self.cfg.embedding_dim, self.cfg.tta_basis)  # (n, E)

    def _lstm(self, rel_t: Tensor, rel_T: Tensor, tta_code: Tensor, h: Tensor, c: Tensor, lstm_bias: Tensor):
        x = torch.stack([rel_t, rel_T - rel_t, rel_T])  # (3, B, D)
        e = self._act(torch.baddbmm(self.enc_b1, x, self.enc_w1))
        e = self._act(torch.baddbmm(self.enc_b2, e, self.enc_w2)) + tta_code  # (3, B, E)
        B = rel_t.shape[0]
        gates = torch.addmm(lstm_bias, torch.cat([e.transpose(0, 1).reshape(B, -1), h], dim=1), self.lstm_w)
        g4 = gates.view(B, 4, self.hidden)
        sig = torch.sigmoid(g4)
        c = sig[:, 1] * c + sig[:, 0] * torch.tanh(g4[:, 2])
        h = sig[:, 3] * torch.tanh(c)
        return h, c

    def _relative(self, x: Tensor, c: Tensor, sn: Tensor, origin: Tensor) -> Tensor:
        """States (..., B, 21) in the heading frame (cos c, sin sn, origin (B, 9))."""
        return torch.cat([_rotate_rows(x[..., :9] - origin, c, -sn), x[..., 9:]], dim=-1)

    def __call__(self, ctx: Tensor, ctx_phase: Tensor, target: Tensor, n: int, style_idx: Tensor | None,
                 latent_noise: float = 0.0, gen: torch.Generator | None = None,
                 progress: Callable[[int], None] | None = None) -> Tensor:
        sp = self.sampler_ref
        B, C = ctx.shape[:2]
        dt = float(self.cfg.dt)
        w_blend = float(self.cfg.phase_blend)
        n_ph = self.cfg.phase_channels
        feat = sp.style_features(style_idx, ctx)
        lstm_bias = torch.addmm(self.lstm_b, feat, self.lstm_w_style) if feat.shape[1] else self.lstm_b.expand(B, -1)
        dec_bias = torch.addmm(self.dec_b0, feat, self.dec_w0_style) if feat.shape[1] else self.dec_b0.expand(B, -1)
        codes = self._tta_table([float(n + C - 1 - k) for k in range(C - 1)] + [float(n - k) for k in range(n)], ctx)
        h = ctx.new_zeros(B, self.hidden)
        c = ctx.new_zeros(B, self.hidden)
        zeros6 = ctx.new_zeros(B, 7)

        def frame(s):
            cs, sn = _heading_cs(s)
            return cs, sn, torch.cat([s[:, 0:2], zeros6], dim=1)

        for k in range(C - 1):
            cs, sn, o = frame(ctx[:, k])
            rel = self._relative(torch.stack([ctx[:, k], target]), cs, sn, o)
            h, c = self._lstm(rel[0], rel[1], codes[k], h, c, lstm_bias)
        s, p = ctx[:, -1], ctx_phase[:, -1]
        out = torch.empty(B, n, st.STATE_DIM, device=ctx.device, dtype=ctx.dtype)
        two_pi_dt = 2.0 * math.pi * dt
        for k in range(n):
            cs, sn, o = frame(s)
            rel = self._relative(torch.stack([s, target]), cs, sn, o)
            rel_t = rel[0]
            h, c = self._lstm(rel_t, rel[1], codes[C - 1 + k], h, c, lstm_bias)
            y = torch.addmm(dec_bias, torch.cat([h, p], dim=1), self.dec_w0)
            if self.dec_first_act:
                y = self._act(y)
            for W, b in self.dec_mid:
                y = self._act(torch.addmm(b, y, W))
            if self.dec_last is not None:
                y = torch.addmm(self.dec_last[1], y, self.dec_last[0])
            ph, amp, freq, z, v = y.split(self.out_sizes, dim=1)
            if latent_noise > 0:
                z = z + latent_noise * torch.randn(z.shape, generator=gen, device=z.device, dtype=z.dtype)
            # phase: the last phase advanced by 2 pi F dt, blended with the prediction, rescaled to |A|
            theta = torch.atan2(p[:, n_ph:], p[:, :n_ph]) + two_pi_dt * freq
            a = amp.abs()
            mix = w_blend * torch.cat([a * torch.cos(theta), a * torch.sin(theta)], dim=1) + (1.0 - w_blend) * ph
            mx, my = mix[:, :n_ph], mix[:, n_ph:]
            r = a / torch.sqrt(mx * mx + my * my + 1e-12)
            p = torch.cat([mx * r, my * r], dim=1)
            # CMoE decoder
            gate_in = torch.cat([p, z], dim=1) if self.gate_uses_latent else p
            g = torch.softmax(self.gate(gate_in), dim=-1).unsqueeze(1)  # (B, 1, K)
            x = torch.cat([rel_t, v, z], dim=1)
            last = len(self.experts) - 1
            for i, (W, b, K, n_out) in enumerate(self.experts):
                if i > 0 and self.latent_every_layer:
                    x = torch.cat([x, z], dim=1)
                x = torch.bmm(g, torch.addmm(b, x, W).view(B, K, n_out)).squeeze(1)
                if i < last:
                    x = torch.nn.functional.elu(x)
            rn = rel_t + x  # heading-frame next state, then Gram-Schmidt of its 6D part
            a1, a2 = rn[:, 3:6], rn[:, 6:9]
            b1 = a1 / a1.norm(dim=1, keepdim=True).clamp_min(1e-8)
            a2p = a2 - (b1 * a2).sum(1, keepdim=True) * b1
            b2 = a2p / a2p.norm(dim=1, keepdim=True).clamp_min(1e-8)
            s = torch.cat([_rotate_rows(torch.cat([rn[:, 0:3], b1, b2], dim=1), cs, sn) + o, rn[:, 9:]], dim=1)
            out[:, k] = s
            if progress is not None:
                progress(k + 1)
        return out
