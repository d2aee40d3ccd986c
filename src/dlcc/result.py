"""The result of a DLCC solve, shared by the collocation and pointwise solvers."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import OptimizeResult

from dlcc.labels import binding_text, joint_unit, label_from


class DLCCResult(OptimizeResult):
    """Dynamic load carrying capacity and everything that explains it.

    Attributes
    ----------
    payload : float
        m*, kg (``nan`` when ``success`` is false).
    success : bool
        True only when the solver converged and the payload was found.
    status : str
        The solver's own status word (e.g. IPOPT's ``Solve_Succeeded``).
    method, mode : str
    problem : str
        Problem name.
    binding : dict
        ``kind`` (``"torque-speed"``, ``"torque-limit"``, ``"cube"``, ...),
        ``joint`` (0-based index or None), ``time_s``; for a torque cap also
        ``source``, where the cap came from (its key path, or ``"URDF <limit
        effort>"`` when the drive table did not set it; set by :func:`dlcc.solve`).
    sensitivities : dict
        key path -> dm*/dp (kg per unit of the parameter), or None where
        not defined (:mod:`dlcc.sensitivity`; the reason is in
        ``extra["sensitivity_notes"]``).
    elasticities : dict
        key path -> ``(p / m*) dm*/dp`` (dimensionless) or None.
    trajectory : dict of numpy arrays
        ``t`` (K,) s; ``q, theta, qd, thetad`` (K, n) rad, rad/s;
        ``u, upper, lower`` (K, n) N m; ``tool, tool_desired`` (K, 3) m;
        with ``constraints.orientation`` ``tool_angle`` (K,) rad, the tool's
        angle to its desired frame.
    verification : dict
        ``max_cube_violation_m`` (m), ``max_envelope_violation_nm`` (N m, or
        N for a prismatic joint: the key name is a contract), the tool's
        ``max_orientation_angle_rad`` (worst angle to its desired frame, rad,
        and its time ``max_orientation_angle_time_s``) and, with
        ``constraints.orientation``, ``max_orientation_violation_rad`` and
        ``orientation_bound_rad``,
        ``max_envelope_violation_joint`` (0-based, None when nothing is
        violated), collocation: ``max_joint_limit_violation`` (rad or m, how
        far the re-integrated motion passes a joint's limits) and
        ``max_joint_limit_violation_joint``, and details from re-integrating
        the optimal control.
    iterations : int
    solve_time_s : float
    nodes : int
    coefficients : dict, pointwise only
        ``actuator`` and ``accuracy`` (K,) arrays of c_a and c_p (c_a with the drives'
        instant ratings); with thermal or gear-average ratings ``cycle`` (n,), per joint
        the load coefficient of its ratings over the cycle (``inf``: none).
    experimental_mass_kg : float, pointwise only
    warnings : list of str
    joint_labels : list of str, set by :func:`dlcc.solve`
        ``joints[i]`` (with the joint's name when it has one), base to tip.
    joint_types : list of str, set by :func:`dlcc.solve`
        ``"revolute"`` or ``"prismatic"`` per joint (units of the summary).
    utilization : dlcc.utilization.Utilization, set by :func:`dlcc.solve`
        When solved: per joint the largest share (%) of each limit along the
        solution's motion at m* (JSON ``utilization``).
    """

    def __repr__(self) -> str:
        payload = self.get("payload")
        return (
            f"DLCCResult(method={self.get('method')!r}, success={self.get('success')!r}, "
            f"status={self.get('status')!r}, payload={payload!r})"
        )

    def control(self, t):
        """Motor torques at time(s) ``t`` (s), interpolated as the scheme implies.

        Returns (n,) for a scalar ``t`` and (K, n) for an array.
        """
        fn = self.get("_control")
        if fn is None:
            raise AttributeError("this result carries no control")
        scalar = np.ndim(t) == 0
        out = fn(np.atleast_1d(np.asarray(t, dtype=float)))
        return out[0] if scalar else out

    @property
    def control_breakpoints(self) -> np.ndarray:
        """Times (s) where the control's interpolant changes piece."""
        return np.asarray(self.get("_breakpoints", []), dtype=float)

    def to_dict(self) -> dict:
        """JSON-able dict with the stable keys of DESIGN.md section 5."""
        binding = self.get("binding") or {}
        verification = self.get("verification") or {}
        out = {
            "problem": self.get("problem"),
            "method": self.get("method"),
            "mode": self.get("mode"),
            "success": bool(self.get("success", False)),
            "status": str(self.get("status", "")),
            "payload_kg": _num(self.get("payload")) if self.get("success") else None,
            "binding": {
                "kind": binding.get("kind"),
                "joint": binding.get("joint"),
                "time_s": _num(binding.get("time_s")),
                **({"source": binding["source"]} if binding.get("source") else {}),
            },
            "iterations": int(self.get("iterations", 0) or 0),
            "solve_time_s": _num(self.get("solve_time_s")),
            "nodes": int(self.get("nodes", 0) or 0),
            "verification": {
                "max_cube_violation_m": _num(verification.get("max_cube_violation_m")),
                "max_envelope_violation_nm": _num(verification.get("max_envelope_violation_nm")),
                **{
                    k: _jsonable(v)
                    for k, v in verification.items()
                    if k not in ("max_cube_violation_m", "max_envelope_violation_nm")
                },
            },
            "sensitivities": {k: _num(v) for k, v in (self.get("sensitivities") or {}).items()},
            "elasticities": {k: _num(v) for k, v in (self.get("elasticities") or {}).items()},
            "warnings": list(self.get("warnings") or []),
        }
        if self.get("method") == "pointwise":
            coefficients = self.get("coefficients") or {}
            out["coefficients"] = {k: _jsonable(v) for k, v in coefficients.items()}
            out["experimental_mass_kg"] = _num(self.get("experimental_mass_kg"))
        extra = self.get("extra") or {}
        out.update({k: _jsonable(v) for k, v in extra.items()})
        utilization = self.get("utilization")
        out["utilization"] = utilization.to_dict() if utilization is not None else None
        return out

    def summary(self) -> str:
        """A readable multi-line summary, one fact per line (docs/reading-a-result.md).

        Lines: ``problem``; ``method`` (mode, collocation scheme, final mesh); ``payload``;
        ``exact``, the exact-tracking payload (R_p = 0) when it differs from
        a collocation payload; ``status``; ``bound by`` (constraint, joint,
        time); for pointwise ``min c_a`` and ``min c_p`` with what they mean;
        ``verified`` (worst violations after re-integration, N m or N by the
        joint; with ``constraints.orientation`` the tool's worst angle to its
        desired frame beside the cube, rad); ``utilized`` (the most used axis and
        limit at m*); ``solver`` (iterations, time); one ``warning`` line each.
        """
        labels = self.get("joint_labels")
        lines = [f"problem   {self.get('problem')}", self._method_line()]
        if self.get("success"):
            payload = f"payload   {self['payload']:.6g} kg"
            m_e = self.get("experimental_mass_kg")
            if self.get("method") == "pointwise" and m_e is not None:
                terms = "c_a, c_p, c_c" if "cycle" in (self.get("coefficients") or {}) else "c_a, c_p"
                payload += f" (= min({terms}) x m_e, m_e = {m_e:.6g} kg)"
            lines.append(payload)
        else:
            lines.append("payload   not found (solver did not succeed)")
        exact = self._exact_line()
        if exact:
            lines.append(exact)
        lines.append(f"status    {self.get('status')}")
        binding = self.get("binding") or {}
        if binding.get("kind"):
            t = binding.get("time_s")
            at = f" at t = {t:.4g} s" if t is not None and np.isfinite(t) else ""
            text = binding_text(binding["kind"], binding.get("joint"), labels, binding.get("source"))
            lines.append(f"bound by  {text}{at}")
        lines.extend(self._coefficient_lines())
        verified = self._verification_line()
        if verified:
            lines.append(verified)
        if self.get("utilization") is not None:
            lines.append(self["utilization"].summary_line())
        iterations = self.get("iterations")
        if iterations:
            noun = "fixed-point iteration" if self.get("method") == "pointwise" else "IPOPT iteration"
            lines.append(f"solver    {_count(iterations, noun)}, {self.get('solve_time_s', 0):.3g} s")
        for w in self.get("warnings") or []:
            lines.append(f"warning   {w}")
        return "\n".join(lines)

    def _method_line(self) -> str:
        scheme = (self.get("extra") or {}).get("scheme") if self.get("method") == "collocation" else None
        how = f"{self.get('mode')}, {scheme}" if scheme else self.get("mode")
        text = f"method    {self.get('method')} ({how}), nodes {self.get('nodes')}"
        requested = (self.get("extra") or {}).get("requested_nodes")
        if requested is not None and requested != self.get("nodes"):
            text += f" (refined from {requested})"
        return text

    def _exact_line(self) -> str | None:
        """The exact-tracking payload beside a collocation payload that differs from it."""
        exact = (self.get("extra") or {}).get("exact_tracking_payload_kg")
        if self.get("method") != "collocation" or exact is None or not self.get("success"):
            return None
        exact = float(exact)
        payload = float(self["payload"])
        if math.isfinite(exact) and abs(exact - payload) <= 1e-6 * max(abs(payload), 1e-9):
            return None
        if self.get("mode") == "point-to-point":
            why = "point-to-point may change the motion"
        else:
            why = "the R_p cube lets the arm leave the path"
        if exact == -math.inf:
            violation = (self.get("extra") or {}).get("violation_without_payload") or {}
            where = f": {violation['text']}" if violation.get("text") else ""
            return (
                f"exact     none: the motors leave their envelope with no payload when the tool "
                f"follows the path exactly (R_p = 0){where}; {why}"
            )
        if not math.isfinite(exact):
            return f"exact     unbounded with the tool exactly on the path (R_p = 0); {why}"
        return f"exact     {exact:.6g} kg with the tool exactly on the path (R_p = 0); {why}"

    def _coefficient_lines(self) -> list[str]:
        coefficients = self.get("coefficients")
        if not coefficients:
            return []
        meaning = {
            "actuator": (
                "c_a",
                "actuator coefficient: every motor stays in its envelope up to "
                "c_a x m_e (inf: no torque grows with the load)",
            ),
            "accuracy": (
                "c_p",
                "accuracy coefficient: the tool stays in the R_p cube up to "
                "c_p x m_e (inf: the load never pushes it out, or R_p = 0)",
            ),
            "cycle": (
                "c_c",
                "cycle coefficient: the thermal and gear-average ratings hold over the cycle up to c_c x m_e",
            ),
        }
        if (self.get("verification") or {}).get("orientation_bound_rad"):
            meaning["accuracy"] = (
                "c_p",
                (
                    "accuracy coefficient: the tool stays in the R_p cube and within "
                    "theta_p of its desired frame up to c_p x m_e (inf: the load never "
                    "pushes it out)"
                ),
            )
        lines = []
        for name in ("actuator", "accuracy", "cycle"):
            label, text = meaning[name]
            values = np.asarray(coefficients.get(name, []), dtype=float)
            if not values.size:
                continue
            if np.all(np.isnan(values)):
                lines.append(f"min {label}   not computed (the accuracy simulation failed)")
                continue
            lines.append(f"min {label}   {np.nanmin(values):<10.6g} {text}")
        return lines

    def _verification_line(self) -> str | None:
        verification = self.get("verification") or {}
        if not verification:
            return None
        cube = verification.get("max_cube_violation_m")
        env = verification.get("max_envelope_violation_nm")
        if cube is None and env is None:
            return None
        cube_text = "not simulated" if cube is None else f"{cube:.3g} m"
        parts = [f"cube violation {cube_text}"]
        bound = verification.get("orientation_bound_rad")
        angle = verification.get("max_orientation_angle_rad")
        if bound is not None and angle is not None:
            parts.append(f"tool angle {angle:.3g} rad (bound {bound:.3g} rad)")
        if env is not None:
            joint = verification.get("max_envelope_violation_joint")
            types = self.get("joint_types")
            if joint is not None and types is not None and 0 <= joint < len(types):
                unit = joint_unit(types[joint], "force")
            elif types is not None and len(set(types)) == 1:
                unit = joint_unit(types[0], "force")
            else:
                unit = joint_unit(None, "force")
            where = "" if joint is None else f" ({label_from(self.get('joint_labels'), joint)})"
            parts.append(f"envelope violation {env:.3g} {unit}{where}")
        limit = verification.get("max_joint_limit_violation")
        if limit is not None and limit > 0:
            joint = verification.get("max_joint_limit_violation_joint")
            types = self.get("joint_types")
            kind = types[joint] if joint is not None and types is not None and 0 <= joint < len(types) else None
            where = "" if joint is None else f" ({label_from(self.get('joint_labels'), joint)})"
            parts.append(f"joint limit passed by {limit:.3g} {joint_unit(kind, 'position')}{where}")
        return "verified  " + ", ".join(parts)


def _count(number: int, noun: str) -> str:
    """``"1 iteration"``, ``"3 iterations"``."""
    return f"{number} {noun}" if number == 1 else f"{number} {noun}s"


def _num(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()] if value.ndim else _jsonable(value.item())
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (float, np.floating)):
        return _num(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value
