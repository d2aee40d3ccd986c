"""The flat NLP's rows that hold the model's constants, for the sensitivity report.

:class:`ModelRows` is the part of
:class:`~dlcc.solvers.collocation.flat.transcription.FlatTranscription` that
:func:`dlcc.solvers.collocation.sensitivity.model_sensitivities` reads: the
cube, torque-speed and torque-cap rows at the check points evaluated with a
model whose constant is moved (one at a time, or all moved models in one
evaluation), their closed-form derivatives in the rotor inertias and
frictions, and the torque caps' sensitivities. It uses the transcription's
``model``, ``P``, ``n_point_rows``, ``row_layout``, ``cube_axes``, ``cap``,
``layout`` and ``basis`` (``y = S w`` at the check points).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.model.drives import gear_torque
from dlcc.model.flat import flat_inverse


class ModelRows:
    """The check-point rows of a flat transcription as functions of the model's constants."""

    _motors = None  # the last _motors_at_checks: (model, (w, p) bytes, result)
    _stacked = None  # the last models_rows' models and their stacked inverse

    # spring damping breaks flatness: its dm*/dd needs the non-flat model
    undefined_fields = {
        "damping": "the flat scheme assumes zero spring damping, so dm*/d(damping) is not "
        "defined there (solver.scheme = 'hermite-simpson' gives it)"
    }

    def model_rows(self, model, w: np.ndarray, p: np.ndarray):
        """The check-point rows that hold the model's constants, evaluated with ``model``.

        At the decision vector ``w`` and NLP parameters ``p``, with ``model``
        (this structure with one constant moved): the cube rows, the
        torque-speed lines and the torque caps through the flatness inverse
        (:func:`dlcc.model.flat.flat_inverse`). The linear rows and the joint
        limits hold no model constant. Returns ``(index into g (R,), values (R,))``
        for :func:`dlcc.solvers.collocation.sensitivity.model_sensitivities`.
        """
        part, d, speed, u, acceleration = self._motors_at_checks(model, w, p)
        tool = model.map(model.tool_position, d[0]) if self.cube_axes else None
        return self._with_cycle_rows(model, w, p, self._constant_rows(part, speed, u, tool, model, acceleration))

    def models_rows(self, models, w: np.ndarray, p: np.ndarray) -> list:
        """:meth:`model_rows` of several models at once, in one evaluation.

        The flatness inverses and tool positions of all ``models`` (variants of
        one structure) are one CasADi function with their common
        subexpressions shared (``casadi.cse``: the kinematics, and all that a
        moved constant does not reach), kept for the last list of models: a
        third to a quarter of the instructions of the models one by one, the
        same values bit for bit.
        Returns one ``(index, values)`` per model.
        """
        if not models:
            return []
        stacked = self._stacked_inverse(models)
        part, d, mass, stiffness = self._check_derivatives(w, p)
        out = self.model.map(stacked, *d, mass, stiffness)
        n, ne = self.model.n, self.model.ne
        width = ne + 3 * n + 3  # theta_e, w, u, wd, tool position
        rows = []
        for i, model in enumerate(models):
            block = out[:, i * width : (i + 1) * width]
            speed, u = block[:, ne : ne + n], block[:, ne + n : ne + 2 * n]
            constant = self._constant_rows(
                part, speed, u, block[:, ne + 3 * n :], model, block[:, ne + 2 * n : ne + 3 * n]
            )
            rows.append(self._with_cycle_rows(model, w, p, constant))
        return rows

    def _with_cycle_rows(self, model, w, p, rows):
        """``rows`` (index, values) with the cycle rows (thermal, gear average) evaluated with
        ``model`` appended: through its flatness inverse at the quadrature points and its
        holding torque at the goal."""
        cycle = getattr(self, "cycle_rows", None)
        if cycle is None:
            return rows
        u, speed, acceleration, duration, _ = self._cycle_motion(model, w, p)
        tau = gear_torque(u, speed, acceleration, model.rotor_inertia, model.friction)
        m = float(np.asarray(w, dtype=float)[0] * self.m_ref)
        hold = np.asarray(model.gravity_torque(self.layout.split(np.asarray(p, dtype=float))["q_goal"], m)).ravel()
        values = cycle.values(u, tau, m, duration, hold)
        index = self.cycle_offset + np.arange(cycle.size)
        return np.concatenate([rows[0], index]), np.concatenate([rows[1], values])

    def _stacked_inverse(self, models) -> ca.Function:
        """The flatness inverse and tool position of every model in ``models``, one function
        with their common subexpressions eliminated (kept for the last list)."""
        if (
            self._stacked is not None
            and len(self._stacked[0]) == len(models)
            and all(a is b for a, b in zip(self._stacked[0], models))
        ):
            return self._stacked[1]
        base = flat_inverse(self.model)
        inputs = [ca.SX.sym(base.name_in(i), base.sparsity_in(i)) for i in range(base.n_in())]
        outputs = [ca.vertcat(*flat_inverse(model)(*inputs), model.tool_position(inputs[0])) for model in models]
        function = ca.Function("flat_inverse_variants", inputs, [ca.cse(ca.vertcat(*outputs))])
        self._stacked = (list(models), function)
        return function

    def _constant_rows(self, part, speed, u, tool, model=None, acceleration=None):
        """``(index into g, values)`` of the cube, torque-speed and torque-cap rows at the check
        points from the motor speeds ``speed`` and torques ``u`` and the tool positions ``tool``
        (arrays (P, n), (P, n), (P, 3); ``tool`` unused without cube rows), and the gear-peak and
        input-speed rows with ``model``'s ``J_r`` and ``B`` and the motor ``acceleration``."""
        P, nr = self.P, self.n_point_rows
        desired = np.asarray(part["tool_desired"], dtype=float).reshape(P, 3)
        columns, index = [], []
        cube = iter(self.cube_axes)
        for r, (kind, j) in enumerate(self.row_layout):
            if kind == "cube":
                axis = next(cube)
                columns.append((tool[:, axis] - desired[:, axis]) / part["deflection"])
            elif kind == "torque-speed":
                columns.append(u[:, j] / part["stall_torque"][j] + speed[:, j] / part["no_load_speed"][j])
            elif kind == "torque-limit":
                columns.append(u[:, j] / self.cap[j])
            elif kind == "gear-peak":
                tau = gear_torque(u[:, j], speed[:, j], acceleration[:, j], model.rotor_inertia[j], model.friction[j])
                columns.append(tau / self.model.ratings.peak[j])
            elif kind == "gear-input-speed":
                columns.append(speed[:, j] / self.model.ratings.speed[j])
            else:
                continue
            index.append(np.arange(P) * nr + r)
        if not columns:
            return np.zeros(0, dtype=int), np.zeros(0)
        return np.stack(index, axis=1).ravel(), np.stack(columns, axis=1).ravel()

    def drive_slopes(self, model, w: np.ndarray, p: np.ndarray) -> dict:
        """The derivatives of the check-point rows in every rotor inertia and friction, closed form.

        ``u`` is affine in both (:func:`dlcc.model.flat.flat_inverse`): per
        kg m^2 of ``J_rj`` the torque-speed line of joint ``j`` moves by
        ``wd_j / tau_sj`` (motor acceleration, rad/s^2, over the stall torque)
        and its torque cap row by ``wd_j / u_max``; per N m s/rad of ``B_j``
        by the motor speed ``w_j`` over the same. No other row holds them.
        At the decision vector ``w`` and NLP parameters ``p``; returns
        ``{(field, joint): (index into g (R,), slopes (R,))}`` for
        :func:`dlcc.solvers.collocation.sensitivity.model_sensitivities`.
        """
        P, nr = self.P, self.n_point_rows
        part, _, speed, _, acceleration = self._motors_at_checks(model, w, p)
        slopes = {}
        for j in range(model.n):
            rows, scales = [], []
            for r, (kind, joint) in enumerate(self.row_layout):
                if joint == j and kind == "torque-speed":
                    rows.append(r)
                    scales.append(float(part["stall_torque"][j]))
                elif joint == j and kind == "torque-limit":
                    rows.append(r)
                    scales.append(float(self.cap[j]))
            index = (np.arange(P)[:, None] * nr + np.array(rows, dtype=int)[None, :]).ravel()
            scales = np.array(scales)[None, :]
            slopes[("rotor_inertia", j)] = (index, (acceleration[:, [j]] / scales).ravel())
            slopes[("friction", j)] = (index, (speed[:, [j]] / scales).ravel())
        cycle = getattr(self, "cycle_rows", None)
        if cycle is not None:
            u, speed_q, accel_q, duration, cycle_time = self._cycle_motion(model, w, p)
        for r, (kind, j) in enumerate(cycle.layout if cycle is not None else ()):
            if kind != "thermal":
                continue  # tau_out = u - J_r w' - B w holds neither: the gear average neither
            index = np.array([self.cycle_offset + r])
            scale = duration / cycle_time / cycle.scale[r] * 2.0
            for name, series in (("rotor_inertia", accel_q), ("friction", speed_q)):
                old_index, old_values = slopes[(name, j)]
                value = scale * (cycle.weights @ (u[:, j] * series[:, j]))
                slopes[(name, j)] = (np.concatenate([old_index, index]), np.concatenate([old_values, [value]]))
        return slopes

    def _cycle_motion(self, model, w, p):
        """At the cycle rows' quadrature points: motor torques, speeds and accelerations (Q, n)
        through ``model``'s flatness inverse, and T and T_c (s)."""
        n = self.model.n
        count = self.quadrature_basis.shape[0] // (5 * n + 1)
        y = np.asarray(self.quadrature_basis @ np.asarray(w, dtype=float)).reshape(count, 5 * n + 1)
        part = self.layout.split(np.asarray(p, dtype=float))
        duration = float(part["duration"])
        d = [y[:, r * n : (r + 1) * n] / duration**r for r in range(5)]
        stiffness = np.tile(np.asarray(part["stiffness"], dtype=float), (count, 1))
        _, speed, u, acceleration = model.map(flat_inverse(model), *d, y[:, 5 * n], stiffness)
        cycle_time = duration if self.cycle_rows.cycle_time is None else self.cycle_rows.cycle_time
        return u, speed, acceleration, duration, cycle_time

    def _motors_at_checks(self, model, w: np.ndarray, p: np.ndarray):
        """At the check points, with ``model``: the split parameters, the derivatives of
        ``q`` in physical time (5 arrays (P, n), rad/s^r), and the motor speeds, torques
        and accelerations (P, n) of :func:`dlcc.model.flat.flat_inverse`.

        The last call's result is kept: a sensitivity report asks for the base
        model's twice, in :meth:`model_rows` and :meth:`drive_slopes`.
        """
        w, p = np.asarray(w, dtype=float), np.asarray(p, dtype=float)
        key = (w.tobytes(), p.tobytes())
        if self._motors is not None and self._motors[0] is model and self._motors[1] == key:
            return self._motors[2]
        part, d, mass, stiffness = self._check_derivatives(w, p)
        _, speed, u, acceleration = model.map(flat_inverse(model), *d, mass, stiffness)
        self._motors = (model, key, (part, d, speed, u, acceleration))
        return self._motors[2]

    def _check_derivatives(self, w, p):
        """At the check points: the split parameters ``p``, the derivatives of ``q`` in physical
        time (5 arrays (P, n), rad/s^r), the payload (P,), kg, and the stiffnesses (P, ne)."""
        n, P = self.model.n, self.P
        y = np.asarray(self.basis @ np.asarray(w, dtype=float)).reshape(P, 5 * n + 1)
        part = self.layout.split(np.asarray(p, dtype=float))
        duration = float(part["duration"])
        d = [y[:, r * n : (r + 1) * n] / duration**r for r in range(5)]
        stiffness = np.tile(np.asarray(part["stiffness"], dtype=float), (P, 1))
        return part, d, y[:, 5 * n], stiffness

    def cap_sensitivity(self, sol, joint: int) -> float:
        """dm*/du_max of one joint's torque cap (kg per N m), from its rows ``u / u_max``."""
        cap = float(self.cap[joint])
        rows = [r for r, (kind, j) in enumerate(self.row_layout) if kind == "torque-limit" and j == joint]
        index = (np.arange(self.P)[:, None] * self.n_point_rows + np.asarray(rows, dtype=int)[None, :]).ravel()
        return float(self.m_ref * np.dot(sol["lam_g"][index], sol["g"][index]) / cap)
