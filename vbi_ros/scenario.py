"""The simulation's parameters (one schema) and the objects they build.

``BRIDGE_SIM_SCHEMA`` is the single definition of every parameter of the vehicle-bridge
simulation: the offline ``vbi-simulate`` CLI validates YAML files and ``--set``
overrides with it, and the ``bridge_sim`` ROS node declares its parameters from it
(ParameterDescriptor description, range and read-only flag come from these entries).
Names are dotted as in the ROS 2 parameter YAML (``bridge_sim: ros__parameters:``).
Units are SI; see docs/conventions.md.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .params import FloatArrayParameter, IntegerArrayParameter, ParameterError, ParameterSchema
from .params import Parameter as P
from .physics.beam import (
    ACCURATE_ELEMENTS,
    MAX_ELEMENTS,
    Bridge,
    analytical_frequencies,
    automatic_elements,
    passing_frequency,
)
from .physics.bridge import BRIDGE_MODELS, MAX_STIFFNESS_LOSS, damage_zones, rigidity_segments
from .physics.modal import MAX_MODES, ModalBridge
from .physics.road import FileRoad, Iso8608Road, RoadProfile, SineRoad, SmoothRoad
from .physics.vbi import SENSOR_SAMPLING, resolved_method
from .physics.vehicle import TWO_AXLE_MODELS, TYRE_MODELS, VEHICLE_MODELS, Axle, Vehicle

__all__ = ["BRIDGE_SIM_SCHEMA", "DAMAGE_PARAMETERS", "NODE_ONLY", "REPORTED_MODES", "TRAFFIC_MODELS",
           "damage_description", "bridge_from_params", "check_damage_request", "check_memory", "memory_estimate",
           "memory_per_step", "memory_per_sample", "contact_tables_made", "vehicle_from_params",
           "traffic_from_params", "road_from_params", "stepper_from_params", "bridge_warnings", "bridge_summary",
           "band_of_interest", "resolved_elements", "resolved_modes", "contact_count"]

#: implementations of the integration step (``solver.method``; VbiStepper's ``method``)
SOLVER_METHODS = ("auto", "fast", "banded", "dense")
#: the damage zones' parameters (equal-length arrays, one entry per zone); bridge_sim takes a
#: run-time change of them at its next pass start
DAMAGE_PARAMETERS = ("bridge.damage.start", "bridge.damage.end", "bridge.damage.stiffness_loss")
#: what bridge_sim's descriptors say about changing them
_DAMAGE_AT_RUN_TIME = ("; may change while bridge_sim runs (applied at the next pass start; change the "
                       "three arrays in one set_parameters_atomically call)")

#: number of bridge modes reported (``bridge_frequencies``) and that the time step must resolve
REPORTED_MODES = 5
#: models of the traffic vehicles (``traffic.model``): a scaled copy of the scanning vehicle,
#: or a single sprung mass
TRAFFIC_MODELS = ("sprung_mass", "same")
#: most traffic vehicles in one run (``traffic.count``)
MAX_TRAFFIC = 50

INF = math.inf

SIMULATION_PARAMETERS = [
    # ------------------------------------------------------------------ bridge
    P("bridge.length", float, 30.0, "m", "Span L of the simply supported bridge",
      0.0, 10000.0, exclusive_minimum=True),
    P("bridge.elastic_modulus", float, 27.5e9, "Pa", "Young's modulus E of the deck",
      0.0, None, exclusive_minimum=True),
    P("bridge.second_moment_of_area", float, 0.175, "m^4", "Second moment of area I of the deck section",
      0.0, None, exclusive_minimum=True),
    P("bridge.mass_per_length", float, 1000.0, "kg/m", "Mass per unit length m̄ of the deck",
      0.0, None, exclusive_minimum=True),
    P("bridge.model", str, "fe", "", "Bridge model: fe (Hermitian finite elements, the paper's) or modal "
      "(analytic modes: C-infinity shapes, no element-passing comb, O(modes) per step)", choices=BRIDGE_MODELS),
    P("bridge.elements", int, 0, "1", "fe: number of equal Hermitian elements (the paper uses 40); 0 = "
      "automatic: the element-passing frequency v/l_e at or above bridge.band_of_interest, at least "
      f"8 elements per half-wave of every mode below it, at most {ACCURATE_ELEMENTS} (finer meshes lose "
      "accuracy to round-off)", 0, MAX_ELEMENTS),
    P("bridge.band_of_interest", float, 0.0, "Hz", "fe: upper edge of the band that must be free of the "
      "element-passing comb k·v/l_e (the automatic mesh; a start-up warning for an explicit one); 0 = the "
      "sensor's Nyquist frequency 1/(2 solver.time_step)", 0.0, 1.0e6),
    P("bridge.modes", int, 0, "1", "modal: number of modes kept; 0 = automatic: every mode below the "
      "integrator's Nyquist frequency solver.substeps/(2 solver.time_step), at least "
      f"{REPORTED_MODES}", 0, MAX_MODES),
    P("bridge.damping_ratio", float, 0.0, "1", "Bridge damping ratio: fe, Rayleigh damping C = a M + b K "
      "with this ratio on modes bridge.damping_modes (others differ: logged at start-up); modal, this "
      "ratio on every mode", 0.0, 0.99),
    IntegerArrayParameter("bridge.damping_modes", int, (1, 2), "1", "fe: the two modes (1-based) the "
                          "Rayleigh damping fit passes through", 1, 10000, length=2, distinct=True),
    FloatArrayParameter("bridge.damage.start", float, (), "m", "Start of each damaged zone (m from the "
                        "left support); one entry per zone, with bridge.damage.end and .stiffness_loss"
                        + _DAMAGE_AT_RUN_TIME, 0.0, 10000.0, read_only=False),
    FloatArrayParameter("bridge.damage.end", float, (), "m", "End of each damaged zone (m from the left "
                        "support), > its start, <= bridge.length; zones must not overlap" + _DAMAGE_AT_RUN_TIME,
                        0.0, 10000.0, read_only=False),
    FloatArrayParameter("bridge.damage.stiffness_loss", float, (), "1", "Fraction of the flexural rigidity "
                        "EI lost in each damaged zone" + _DAMAGE_AT_RUN_TIME, 0.0, MAX_STIFFNESS_LOSS,
                        read_only=False),
    # ----------------------------------------------------------------- vehicle
    P("vehicle.model", str, "wheel_two_mass", "", "Vehicle model: sprung_mass (single mass, point "
      "contact), two_mass (body + axle, point contact), wheel_two_mass (body + axle on a rigid wheel "
      "of radius R following the road envelope; the paper's model), quarter_car (body + axle + a tyre "
      "spring-dashpot to the wheel's contact path), two_axle (a body with bounce and pitch on two axles, "
      "each with its own unsprung mass, suspension and wheel)", choices=VEHICLE_MODELS),
    P("vehicle.sprung_mass", float, 1500.0, "kg", "Body (sprung) mass m_v (two_axle: the whole body)", 0.0, None,
      exclusive_minimum=True),
    P("vehicle.unsprung_mass", float, 150.0, "kg", "Axle (unsprung) mass m_u (two_axle: the front axle's); "
      "ignored by sprung_mass", 0.0, None),
    P("vehicle.suspension_stiffness", float, 170000.0, "N/m", "Suspension stiffness k_v (two_axle: the front "
      "axle's)", 0.0, None, exclusive_minimum=True),
    P("vehicle.damping_ratio", float, 0.0, "1", "Suspension damping ratio ζ = c_v / (2 √(k_v m_v)) (two_axle: "
      "the front axle's, relative to the body mass it carries at rest, m_v d_r/a)", 0.0, 10.0),
    P("vehicle.wheel_radius", float, 0.3, "m", "Wheel radius R (two_axle: the front wheel's); used by "
      "wheel_two_mass, quarter_car and two_axle (0 = point contact)", 0.0, 5.0),
    P("vehicle.tyre_stiffness", float, 0.0, "N/m", "Tyre stiffness k_t between the axle and the wheel's "
      "contact path (two_axle: the front tyre's); quarter_car needs > 0, two_axle: 0 = a rigid wheel",
      0.0, None),
    P("vehicle.tyre_damping_ratio", float, 0.0, "1", "Tyre damping ratio ζ_t = c_t / (2 √(k_t m_u)) (two_axle: "
      "the front tyre's)", 0.0, 10.0),
    P("vehicle.pitch_inertia", float, 0.0, "kg m^2", "two_axle: the body's pitch moment of inertia about its "
      "centre (about the lateral axis), > 0", 0.0, None),
    P("vehicle.axle_spacing", float, 0.0, "m", "two_axle: distance a between the front and the rear axle, > 0",
      0.0, 100.0),
    P("vehicle.front_axle_distance", float, 0.0, "m", "two_axle: distance d_f of the front axle ahead of the "
      "body centre, in (0, vehicle.axle_spacing) (the rear axle is a − d_f behind it)", 0.0, 100.0),
    P("vehicle.rear.unsprung_mass", float, 150.0, "kg", "two_axle: the rear axle's unsprung mass", 0.0, None),
    P("vehicle.rear.suspension_stiffness", float, 170000.0, "N/m", "two_axle: the rear suspension's stiffness",
      0.0, None, exclusive_minimum=True),
    P("vehicle.rear.damping_ratio", float, 0.0, "1", "two_axle: the rear suspension's damping ratio, relative "
      "to the body mass it carries at rest (m_v d_f/a)", 0.0, 10.0),
    P("vehicle.rear.wheel_radius", float, 0.3, "m", "two_axle: the rear wheel's radius (0 = point contact)",
      0.0, 5.0),
    P("vehicle.rear.tyre_stiffness", float, 0.0, "N/m", "two_axle: the rear tyre's stiffness; 0 = a rigid wheel",
      0.0, None),
    P("vehicle.rear.tyre_damping_ratio", float, 0.0, "1", "two_axle: the rear tyre's damping ratio "
      "c_t / (2 √(k_t m_u))", 0.0, 10.0),
    P("vehicle.speed", float, 5.0, "m/s", "Constant forward speed v", 0.0, 200.0, exclusive_minimum=True),
    P("vehicle.start_position", float, 0.0, "m", "Wheel-centre position x_c at t = 0 (0 = left support; "
      "two_axle: the front wheel's)", -10000.0, 10000.0),
    P("vehicle.contact_moment", bool, True, "", "Include the contact moment M_c = f_c Δx and the Δx "
      "terms of Eqs. (22.7)-(22.10) (wheels of radius R > 0 only; Δx = 0 for point contact)"),
    # ----------------------------------------------------------------- traffic
    P("traffic.count", int, 0, "1", "Additional vehicles crossing the bridge in the same run, in the same "
      "direction and lane, coupled to it in the same step (they publish nothing)", 0, MAX_TRAFFIC),
    P("traffic.model", str, "sprung_mass", "", "Traffic vehicles: sprung_mass (a single sprung mass of "
      "traffic.mass on a suspension of traffic.body_frequency and traffic.damping_ratio, point contact) or "
      "same (the scanning vehicle's model, every mass, inertia and stiffness scaled to traffic.mass: the "
      "same frequencies and damping ratios)", choices=TRAFFIC_MODELS),
    FloatArrayParameter("traffic.headway", float, (), "s", "Per traffic vehicle (one entry for all, or "
                        "traffic.count entries): the time between the previous vehicle's front axle (the "
                        "scanning vehicle's for the first) and this one's passing the bridge's entry x = 0; "
                        "negative = ahead of it.  Vehicles must not overlap during the pass",
                        -3600.0, 3600.0),
    FloatArrayParameter("traffic.mass", float, (), "kg", "Per traffic vehicle (one entry for all, or "
                        "traffic.count entries): its total mass", 0.0, 1.0e6, exclusive_minimum=True),
    FloatArrayParameter("traffic.speed", float, (), "m/s", "Per traffic vehicle (one entry for all, or "
                        "traffic.count entries): its constant speed", 0.0, 200.0, exclusive_minimum=True),
    P("traffic.body_frequency", float, 2.0, "Hz", "traffic.model sprung_mass: the bounce frequency "
      "√(k/m)/2π of its suspension (heavy vehicles: 1.5-4 Hz)", 0.0, 100.0, exclusive_minimum=True),
    P("traffic.damping_ratio", float, 0.1, "1", "traffic.model sprung_mass: its suspension's damping ratio",
      0.0, 10.0),
    # -------------------------------------------------------------------- road
    P("road.profile", str, "smooth", "", "Road roughness profile: smooth, sine, iso8608 or file",
      choices=("smooth", "sine", "iso8608", "file")),
    P("road.iso_class", str, "A", "", "ISO 8608 roughness class (geometric-mean G_d(n0))",
      choices=tuple("ABCDEFGH")),
    P("road.seed", int, 0, "1", "Seed of the random phases of the ISO 8608 profile", 0, 2**31 - 1),
    P("road.min_wavenumber", float, 0.01, "cycles/m", "Lower limit n_min of the ISO 8608 spatial band",
      0.0, 1000.0, exclusive_minimum=True),
    P("road.max_wavenumber", float, 2.83, "cycles/m", "Upper limit n_max of the ISO 8608 spatial band",
      0.0, 1000.0, exclusive_minimum=True),
    P("road.harmonics", int, 1000, "1", "Number of harmonics of the ISO 8608 profile", 1, 200000),
    P("road.sine_amplitude", float, 0.001, "m", "Amplitude of the sine profile", 0.0, 1.0),
    P("road.sine_wavelength", float, 2.0, "m", "Wavelength of the sine profile", 0.0, None,
      exclusive_minimum=True),
    P("road.file", str, "", "", "CSV file of the profile (columns x, r in metres) for profile 'file'"),
    P("road.file_interpolation", str, "linear", "", "Between the file's points: linear (a polyline; "
      "every point is a slope kink, felt as an impulse, right for obstacles and for a path "
      "sampled at the file's spacing) or cubic (C2 spline: the file as samples of a smooth road)",
      choices=FileRoad.KINDS),
    # ------------------------------------------------------------------ solver
    P("solver.time_step", float, 0.001, "s", "Sensor sampling period Δt (one output sample per Δt)",
      0.0, 1.0, exclusive_minimum=True),
    P("solver.substeps", int, 1, "1", "Internal Newmark steps per sensor period (removes the "
      "integrator's period error, docs/physics.md §4)", 1, 1000),
    P("solver.method", str, "auto", "", "Implementation of the same Newmark step: auto (fast when numba "
      "imports, else banded), fast (the compiled kernel), banded (numpy/LAPACK, the reference the kernel "
      "is checked against: ~100x slower) or dense (a dense solve of the assembled system; small bridges "
      "only)", choices=SOLVER_METHODS),
    # -------------------------------------------------------------- simulation
    P("simulation.duration", float, 0.0, "s", "Duration of one pass; 0 = until the wheel centre leaves "
      "the bridge", 0.0, 1.0e6),
    P("gravity", float, 9.81, "m/s^2", "Gravitational acceleration g", 0.0, 100.0),
    P("imu.sampling", str, "filtered", "", "What the accelerometers report at each sample: filtered "
      "(the acceleration through the sensor's anti-alias low-pass, flat to 0.4/time_step, -120 dB "
      "from 0.6/time_step, ~2.8 ms delay at 1 kHz; applied at the integrator's rate when "
      "solver.substeps > 1, nothing to remove with 1: docs/physics.md), point (the instantaneous "
      "acceleration, as the paper: with sub-steps the bridge's modes above 1/(2 time_step) fold "
      "into the band) or average (the mean over the sensor period, an integrating sensor)",
      choices=SENSOR_SAMPLING),
]


#: parameters of the ``bridge_sim`` node only (the offline CLI accepts and ignores them)
NODE_PARAMETERS = [
    P("simulation.real_time_factor", float, 1.0, "1", "Simulated seconds per wall-clock second: 1 real "
      "time, larger is faster, 0 as fast as the simulator can publish (readers that do not keep up "
      "lose samples from their queues)",
      0.0, 1000.0, read_only=False),
    P("simulation.passes", int, 1, "1", "Crossings in a row (0 = until stopped); each starts from the "
      "initial state, sim time keeps running", 0, 10**9),
    P("simulation.exit_when_done", bool, True, "", "Shut the node down after the last pass"),
    P("simulation.wait_for_subscribers", int, 0, "1", "Before the first sample, wait until this many "
      "subscribers listen to vehicle/body/imu", 0, 1000),
    P("simulation.wait_timeout", float, 30.0, "s", "Longest wait for those subscribers (wall clock); "
      "then start anyway", 0.0, 3600.0),
    P("imu.noise_density", float, 0.0, "m/s^2/sqrt(Hz)", "White accelerometer noise density (one-sided); "
      "per-sample std = density * sqrt(1 / (2 time_step)); 0 = exact", 0.0, 10.0),
    P("imu.seed", int, 0, "1", "Seed of the accelerometer noise", 0, 2**31 - 1),
    P("imu.gyro_noise_density", float, 0.0, "rad/s/sqrt(Hz)", "two_axle: white gyro noise density of the body "
      "IMU's angular velocity (one-sided); per-sample std = density * sqrt(1 / (2 time_step)); 0 = exact",
      0.0, 10.0),
    P("imu.body_frame_id", str, "vehicle_body", "", "frame_id of vehicle/body/imu (REP 103: z up)"),
    P("imu.axle_frame_id", str, "vehicle_axle", "", "frame_id of vehicle/axle/imu (REP 103: z up)"),
    P("imu.front_axle_frame_id", str, "vehicle_front_axle", "", "two_axle: frame_id of vehicle/front_axle/imu"),
    P("imu.rear_axle_frame_id", str, "vehicle_rear_axle", "", "two_axle: frame_id of vehicle/rear_axle/imu"),
    P("odom.frame_id", str, "bridge", "", "frame_id of vehicle/odom: x along the bridge from the left "
      "support"),
    P("odom.child_frame_id", str, "base_link", "", "child_frame_id of vehicle/odom: the vehicle frame, at "
      "the wheel centre's x (two_axle: the body centre's, pitched with the body; docs/conventions.md, Frames)"),
    P("odom.rate", float, 100.0, "Hz", "Rate of vehicle/odom; 0 = every sensor sample", 0.0, 100000.0),
]

#: the parameters of this schema that only the node uses
NODE_ONLY = frozenset(p.name for p in NODE_PARAMETERS)


def _check_consistency(v: Mapping[str, Any]) -> None:
    """Cross-field rules: ISO band order, profile file given, time step vs modes, road
    sampling along the wheel path vs the road's shortest wavelength, start position."""
    if v["road.profile"] == "iso8608" and not v["road.max_wavenumber"] > v["road.min_wavenumber"]:
        raise ParameterError("road.max_wavenumber", v["road.max_wavenumber"],
                             f"> road.min_wavenumber = {v['road.min_wavenumber']:g} cycles/m",
                             "empty ISO 8608 band")
    if v["road.profile"] == "file":
        path = v["road.file"]
        if not path:
            raise ParameterError("road.file", path, "path of an existing CSV file",
                                 "road.profile is 'file' but no file is given")
        if not Path(path).is_file():
            raise ParameterError("road.file", path, "path of an existing CSV file", "file not found")
        file_spacing = _check_file_road(v)
    with np.errstate(all="ignore"):
        f = analytical_frequencies(v["bridge.length"], v["bridge.elastic_modulus"],
                                   v["bridge.second_moment_of_area"], v["bridge.mass_per_length"],
                                   REPORTED_MODES)
    if not (np.all(np.isfinite(f)) and f[0] > 0.0):
        raise ParameterError("bridge.elastic_modulus", v["bridge.elastic_modulus"],
                             "E, I, m̄ and L giving finite, positive natural frequencies",
                             f"with bridge.length = {v['bridge.length']!r} m, second_moment_of_area = "
                             f"{v['bridge.second_moment_of_area']!r} m^4, mass_per_length = "
                             f"{v['bridge.mass_per_length']!r} kg/m the frequencies are "
                             f"{float(f[0]):g}..{float(f[-1]):g} Hz")
    dt_max = 1.0 / (2.0 * f[-1])
    if v["solver.time_step"] >= dt_max:
        raise ParameterError("solver.time_step", v["solver.time_step"], f"(0, {dt_max:.6g}) s",
                             f"sampling cannot resolve bridge mode {REPORTED_MODES} "
                             f"({f[-1]:.4g} Hz): Nyquist frequency must exceed it")
    # the wheel path is sampled at every internal step, v·Δt/n apart: at least 2 samples
    # per shortest road wavelength, or the road input (and r̄'' from it) is aliased; a
    # minimum only: r̄'' of those components is still underestimated (docs/physics.md §6)
    shortest = None
    if v["road.profile"] == "iso8608":
        shortest = 1.0 / v["road.max_wavenumber"]
    elif v["road.profile"] == "sine":
        shortest = v["road.sine_wavelength"]
    elif v["road.profile"] == "file":
        shortest = 2.0 * file_spacing
    if shortest is not None:
        fastest = max([v["vehicle.speed"]] + _traffic_values(v, "traffic.speed"))
        which = "vehicle.speed" if fastest == v["vehicle.speed"] else "the fastest traffic.speed"
        spacing = fastest * v["solver.time_step"] / v["solver.substeps"]
        if spacing > shortest / 2.0 * (1.0 + 1e-9):
            need = math.ceil(2.0 * fastest * v["solver.time_step"] / shortest)
            raise ParameterError("solver.substeps", v["solver.substeps"], f"integer >= {need}",
                                 f"the road is sampled every {1e3 * spacing:.3g} mm along the path "
                                 f"({which} × solver.time_step / solver.substeps), more than "
                                 f"half its shortest wavelength {1e3 * shortest:.3g} mm"
                                 + (" (twice the file's median point spacing)"
                                    if v["road.profile"] == "file" else ""))
    span = v["vehicle.axle_spacing"] if v["vehicle.model"] in TWO_AXLE_MODELS else 0.0
    if v["simulation.duration"] == 0.0 and v["vehicle.start_position"] - span >= v["bridge.length"]:
        raise ParameterError("vehicle.start_position", v["vehicle.start_position"],
                             f"< bridge.length = {v['bridge.length']:g} m"
                             + (f" + vehicle.axle_spacing = {span:g} m" if span else "")
                             + " when simulation.duration = 0",
                             "the " + ("rear wheel" if span else "wheel") + " starts beyond the bridge")


def _check_file_road(v: Mapping[str, Any]) -> float:
    """Rules for a CSV road (``road.profile: file``); returns the file's typical (median)
    point spacing on the bridge, m, whose Nyquist wavelength (twice it) is the shortest
    the file can carry.

    * The file must cover the bridge span [0, L]: outside its x range the road is held
      flat at the end value, so a file that stops short (or is in other units or another
      origin) would silently put a flat road under part of the deck.
    * a wheel of radius R > 0 (wheel_two_mass, quarter_car, two_axle): no two points on the
      bridge more than its radius apart (the smallest wheel's).
      The wheel's size matters through the road features it bridges, which are shorter
      than its footprint (2R); a profile sampled coarser than R cannot carry any of them,
      and the wheel then rolls around the corners of the interpolating polyline, which
      are artefacts of the sampling, not features of the road.
    """
    path = v["road.file"]
    try:
        road = FileRoad(path, kind=v["road.file_interpolation"])
    except ValueError as exc:
        raise ParameterError("road.file", path, "a CSV of x, r in metres", str(exc)) from None
    length = v["bridge.length"]
    x = road.x
    if x[0] > 0.0 or x[-1] < length:
        raise ParameterError("road.file", path, f"a profile covering the bridge span [0, {length:g}] m",
                             f"its x runs over [{x[0]:g}, {x[-1]:g}] m; outside that the road would "
                             f"be flat (x in metres from the left support)")
    # segments that overlap the span
    first = max(0, int(np.searchsorted(x, 0.0, side="right")) - 1)
    last = min(x.size - 1, int(np.searchsorted(x, length, side="left")))
    gaps = np.diff(x[first:last + 1])
    radii = [r for r in _wheel_radii(v) if r > 0.0]
    if radii:
        radius = min(radii)
        name = "vehicle.wheel_radius" if radius == v["vehicle.wheel_radius"] else "vehicle.rear.wheel_radius"
        worst = int(np.argmax(gaps))
        if gaps[worst] > radius:
            raise ParameterError("road.file", path, f"profile points at most {name} = "
                                 f"{radius:g} m apart on the bridge",
                                 f"points {gaps[worst]:.4g} m apart at x = {x[first + worst]:g} m: a "
                                 f"profile sampled coarser than the wheel radius cannot show what the "
                                 f"wheel's size filters (resample the profile, or use a point-contact "
                                 f"vehicle.model)")
    return float(np.median(gaps))


def _check_bridge(v: Mapping[str, Any]) -> None:
    """Rules for the bridge model: mesh size, Rayleigh modes, damage zones (each zone in the
    span with start < end, equal array lengths, no overlaps)."""
    if v["bridge.elements"] == 1:
        raise ParameterError("bridge.elements", 1, f"0 (automatic) or an integer in [2, {MAX_ELEMENTS}]",
                             "one element cannot bend between the supports")
    if v["bridge.model"] == "fe" and v["bridge.damping_ratio"] > 0.0 and v["bridge.elements"] > 0:
        top = max(v["bridge.damping_modes"])
        if top > 2 * v["bridge.elements"]:
            raise ParameterError("bridge.damping_modes", list(v["bridge.damping_modes"]),
                                 f"modes 1..{2 * v['bridge.elements']} (2 x bridge.elements)",
                                 f"the {v['bridge.elements']}-element model has only "
                                 f"{2 * v['bridge.elements']} modes")
    start, end, loss = (v[f"bridge.damage.{k}"] for k in ("start", "end", "stiffness_loss"))
    for name, values in (("bridge.damage.end", end), ("bridge.damage.stiffness_loss", loss)):
        if len(values) != len(start):
            raise ParameterError(name, list(values), f"{len(start)} entries, one per bridge.damage.start",
                                 "bridge.damage.start, .end and .stiffness_loss need equal lengths")
    length = v["bridge.length"]
    for i, (a, b) in enumerate(zip(start, end)):
        if a >= length:
            raise ParameterError("bridge.damage.start", list(start), f"each in [0, bridge.length = {length:g}) m",
                                 f"zone {i} starts at {a:g} m, beyond the span")
        if not a < b:
            raise ParameterError("bridge.damage.end", list(end), "each > its bridge.damage.start",
                                 f"zone {i} is [{a:g}, {b:g}] m")
        if b > length:
            raise ParameterError("bridge.damage.end", list(end), f"each <= bridge.length = {length:g} m",
                                 f"zone {i} ends at {b:g} m, beyond the span")
    order = sorted(range(len(start)), key=lambda i: start[i])
    for i, j in zip(order, order[1:]):
        if start[j] < end[i]:
            raise ParameterError("bridge.damage.start", list(start), "zones that do not overlap (they may touch)",
                                 f"zone {j} [{start[j]:g}, {end[j]:g}] m overlaps zone {i} "
                                 f"[{start[i]:g}, {end[i]:g}] m")


def _wheel_radii(v: Mapping[str, Any]) -> list[float]:
    """Radius of each of the scanning vehicle's wheels (m; 0 = point contact)."""
    model = v["vehicle.model"]
    if model not in ("wheel_two_mass", "quarter_car", "two_axle"):
        return [0.0]
    if model in TWO_AXLE_MODELS:
        return [v["vehicle.wheel_radius"], v["vehicle.rear.wheel_radius"]]
    return [v["vehicle.wheel_radius"]]


def _check_vehicle(v: Mapping[str, Any]) -> None:
    """Rules of the tyre and two-axle models: a quarter_car has a tyre, a tyred axle a mass,
    two axles are apart with the body centre between them, and the body can pitch."""
    model = v["vehicle.model"]
    if model == "quarter_car" and not v["vehicle.tyre_stiffness"] > 0.0:
        raise ParameterError("vehicle.tyre_stiffness", v["vehicle.tyre_stiffness"], "double > 0 N/m for quarter_car",
                             "the quarter car's tyre needs a stiffness (a rigid wheel is two_mass or wheel_two_mass)")
    if model in TYRE_MODELS:
        prefixes = ("vehicle.", "vehicle.rear.") if model in TWO_AXLE_MODELS else ("vehicle.",)
        for prefix in prefixes:
            if v[prefix + "tyre_stiffness"] > 0.0 and not v[prefix + "unsprung_mass"] > 0.0:
                raise ParameterError(prefix + "unsprung_mass", v[prefix + "unsprung_mass"],
                                     f"double > 0 kg with {prefix}tyre_stiffness > 0",
                                     "a tyred axle needs a mass (a massless axle between two springs has no "
                                     "dynamics)")
    if model not in TWO_AXLE_MODELS:
        return
    a = v["vehicle.axle_spacing"]
    if not a > 0.0:
        raise ParameterError("vehicle.axle_spacing", a, "double in (0, 100] m for two_axle",
                             "two axles need a distance between them")
    d = v["vehicle.front_axle_distance"]
    if not 0.0 < d < a:
        raise ParameterError("vehicle.front_axle_distance", d, f"double in (0, vehicle.axle_spacing = {a:g}) m",
                             "the body centre must lie between the axles (else an axle carries no load or "
                             "lifts off)")
    if not v["vehicle.pitch_inertia"] > 0.0:
        raise ParameterError("vehicle.pitch_inertia", v["vehicle.pitch_inertia"], "double > 0 kg m^2 for two_axle",
                             "the body must have a pitch moment of inertia")


def _traffic_values(v: Mapping[str, Any], name: str) -> list[float]:
    """One value per traffic vehicle of the array parameter ``name`` (one entry for all)."""
    count = v["traffic.count"]
    values = list(v[name])
    if count == 0:
        return []
    if len(values) == 1:
        return values * count
    return values


def _check_traffic(v: Mapping[str, Any]) -> None:
    """Rules of the traffic: an entry for all or one per vehicle in each array, and
    vehicles that never overlap (their axle spans, along the road) during the pass."""
    count = v["traffic.count"]
    if count == 0:
        return
    for name in ("traffic.headway", "traffic.mass", "traffic.speed"):
        if len(v[name]) not in (1, count):
            raise ParameterError(name, list(v[name]), f"1 entry (for all) or {count} (traffic.count)",
                                 f"{len(v[name])} entries")
    speeds = [v["vehicle.speed"]] + _traffic_values(v, "traffic.speed")
    span = v["vehicle.axle_spacing"] if v["vehicle.model"] in TWO_AXLE_MODELS else 0.0
    spans = [span] + [span if v["traffic.model"] == "same" else 0.0] * count
    # front axle of each vehicle at t = 0, from the times its front axle passes x = 0
    entry = -v["vehicle.start_position"] / v["vehicle.speed"]
    fronts = [v["vehicle.start_position"]]
    for headway, speed in zip(_traffic_values(v, "traffic.headway"), speeds[1:]):
        entry += headway
        fronts.append(-speed * entry)
    duration = (_pass_samples(v) - 1) * v["solver.time_step"]
    names = ["the scanning vehicle"] + [f"traffic vehicle {i + 1}" for i in range(count)]
    for i in range(count + 1):
        for j in range(i + 1, count + 1):
            when = _overlap(fronts[i], spans[i], speeds[i], fronts[j], spans[j], speeds[j], duration)
            if when is not None:
                x = fronts[j] + speeds[j] * when
                raise ParameterError("traffic.headway", list(v["traffic.headway"]),
                                     "headways that keep the vehicles apart during the pass",
                                     f"{names[i]} and {names[j]} overlap at t = {when:.3g} s near x = {x:.4g} m "
                                     f"(speeds {speeds[i]:g} and {speeds[j]:g} m/s, axle spans {spans[i]:g} and "
                                     f"{spans[j]:g} m; the pass lasts {duration:.4g} s)")


def _overlap(front_a, span_a, speed_a, front_b, span_b, speed_b, duration):
    """First t in [0, duration] at which the axle spans [front − span, front] + speed·t of
    two vehicles touch or overlap, or None."""
    lo, hi = 0.0, duration
    # overlap: rear_a <= front_b and rear_b <= front_a, each linear in t: g0 + g1 t <= 0
    for g0, g1 in ((front_a - span_a - front_b, speed_a - speed_b), (front_b - span_b - front_a, speed_b - speed_a)):
        if g1 == 0.0:
            if g0 > 0.0:
                return None
        elif g1 > 0.0:
            hi = min(hi, -g0 / g1)
        else:
            lo = max(lo, -g0 / g1)
    return lo if lo <= hi else None


BRIDGE_SIM_SCHEMA = ParameterSchema("bridge_sim", SIMULATION_PARAMETERS + NODE_PARAMETERS,
                                    [_check_bridge, _check_vehicle, _check_consistency, _check_traffic])


def band_of_interest(p: Mapping[str, Any]) -> float:
    """Upper edge (Hz) of the band kept free of the FE element-passing comb:
    ``bridge.band_of_interest``, or the sensor's Nyquist frequency 1/(2Δt) when 0."""
    return p["bridge.band_of_interest"] or 1.0 / (2.0 * p["solver.time_step"])


def _first_frequency(p: Mapping[str, Any]) -> float:
    return float(analytical_frequencies(p["bridge.length"], p["bridge.elastic_modulus"],
                                        p["bridge.second_moment_of_area"], p["bridge.mass_per_length"], 1)[0])


def resolved_elements(p: Mapping[str, Any]) -> int:
    """``bridge.elements``, or the automatic mesh when it is 0
    (:func:`vbi_ros.physics.beam.automatic_elements` for ``band_of_interest(p)``)."""
    if p["bridge.elements"]:
        return int(p["bridge.elements"])
    return automatic_elements(p["bridge.length"], p["vehicle.speed"], band_of_interest(p), _first_frequency(p),
                              REPORTED_MODES)


def resolved_modes(p: Mapping[str, Any]) -> int:
    """``bridge.modes``, or when it is 0 every mode of the undamaged beam below the
    integrator's Nyquist frequency n/(2Δt) (higher ones the Newmark step cannot show at
    their frequency), at least REPORTED_MODES, at most MAX_MODES."""
    if p["bridge.modes"]:
        return int(p["bridge.modes"])
    nyquist = p["solver.substeps"] / (2.0 * p["solver.time_step"])
    ratio = nyquist / _first_frequency(p)          # finite: the time-step check has passed
    return max(REPORTED_MODES, min(MAX_MODES, int(math.floor(math.sqrt(min(ratio, MAX_MODES**2 + 1.0))))))


def bridge_from_params(p: Mapping[str, Any]):
    """The bridge model (:class:`~vbi_ros.physics.beam.Bridge` or
    :class:`~vbi_ros.physics.modal.ModalBridge`) described by validated parameters."""
    common = dict(length=p["bridge.length"], elastic_modulus=p["bridge.elastic_modulus"],
                  second_moment_of_area=p["bridge.second_moment_of_area"],
                  mass_per_length=p["bridge.mass_per_length"], damping_ratio=p["bridge.damping_ratio"],
                  damage=damage_zones(p["bridge.damage.start"], p["bridge.damage.end"],
                                      p["bridge.damage.stiffness_loss"]))
    if p["bridge.model"] == "modal":
        return ModalBridge(modes=resolved_modes(p), **common)
    try:
        return Bridge(elements=resolved_elements(p), damping_modes=tuple(p["bridge.damping_modes"]), **common)
    except ValueError as exc:   # Rayleigh modes beyond an automatic mesh's (not the case in practice)
        raise ParameterError("bridge.damping_modes", list(p["bridge.damping_modes"]), "modes of the model",
                             str(exc)) from None


def check_damage_request(params: Mapping[str, Any], damage_at: int | None, passes: int, *,
                         option: str = "--damage-at", first: int = 0) -> None:
    """Refuse a request to switch the configured damage on after pass ``damage_at`` (the
    command-line ``option``; ``vbi-campaign --damage-at``, ``vbi-scan --damage-at-pass``)
    when the configuration has no damage zone, or ``damage_at`` is not in
    [``first``, passes - 1] (``passes`` 0 = unlimited: no upper bound)."""
    if damage_at is None:
        return
    if not params[DAMAGE_PARAMETERS[0]]:
        raise ParameterError(option, damage_at, "a configuration with at least one damage zone: "
                             "bridge.damage.start, .end and .stiffness_loss in its bridge_sim section (or --set)",
                             f"{option} K runs passes 1..K on the healthy bridge and the configured damage zones "
                             "after them, but bridge.damage.start is empty")
    if damage_at < first or (passes and damage_at >= passes):
        top = f"{passes - 1}] (passes = {passes})" if passes else "inf) (passes unlimited)"
        raise ParameterError(option, damage_at, f"integer in [{first}, {top}", "out of range")


def bridge_warnings(p: Mapping[str, Any]) -> list[str]:
    """Start-up warnings about the bridge model (logged by bridge_sim, printed by vbi-simulate):
    an FE mesh whose element-passing comb k·v/l_e starts inside the band of interest, and an
    explicit mesh too fine for double precision."""
    if p["bridge.model"] != "fe":
        return []
    out = []
    band = band_of_interest(p)
    elements = resolved_elements(p)
    if elements > ACCURATE_ELEMENTS:
        out.append(f"bridge.elements = {elements} is finer than {ACCURATE_ELEMENTS} elements: the Hermitian beam's "
                   f"round-off (condition number ~ elements^4) then spoils the contact response (the body "
                   f"acceleration by 0.2 % of its peak at 1500 elements, 1-2 % at 2500); use bridge.model: modal")
    f_pass = passing_frequency(p["bridge.length"], elements, p["vehicle.speed"])
    if f_pass >= band * (1.0 - 1e-9):
        return out
    comb = math.ceil(p["bridge.length"] * band / p["vehicle.speed"]) if f_pass > 0 else math.inf
    if not p["bridge.elements"]:
        where = f"the automatic mesh, capped at {elements} elements (finer ones lose accuracy to round-off),"
        advice = "lower bridge.band_of_interest"
    else:
        where = f"bridge.elements = {elements}"
        advice = (f"bridge.elements: 0 chooses {resolved_elements(dict(p, **{'bridge.elements': 0}))}"
                  if comb <= ACCURATE_ELEMENTS else "no accurate mesh can clear the band at this speed")
    out.append(f"{where} puts the element-passing frequency v/l_e = {f_pass:.4g} Hz inside the band of interest "
               f"(up to {band:.4g} Hz, bridge.band_of_interest): the contact response carries a comb at "
               f"multiples of {f_pass:.4g} Hz (the Hermitian beam's curvature jumps at every node); "
               f"{advice}, or use bridge.model: modal")
    return out


def damage_description(p: Mapping[str, Any]) -> str:
    """The damage zones of ``p`` in words: ``"no damage"`` or ``"EI -30 % on [13.5, 16.5] m"``."""
    zones = damage_zones(*(p[name] for name in DAMAGE_PARAMETERS))
    if not zones:
        return "no damage"
    return ", ".join(f"EI -{100 * z.stiffness_loss:.3g} % on [{z.start:g}, {z.end:g}] m" for z in zones)


def bridge_summary(bridge, p: Mapping[str, Any]) -> str:
    """One line on the bridge model: mesh or modes, and the damping ratios of modes 1-5."""
    zeta = bridge.damping_ratios(REPORTED_MODES)
    if bridge.model == "fe":
        what = (f"fe, {bridge.n_elements} Hermitian elements (l_e = {bridge.element_length:.4g} m, v/l_e = "
                f"{passing_frequency(bridge.length, bridge.elements, p['vehicle.speed']):.4g} Hz)")
    else:
        what = f"modal, {bridge.modes} modes"
    if bridge.damage:
        what += f", {len(bridge.damage)} damaged zone{'s' if len(bridge.damage) > 1 else ''}"
    return (f"bridge {what}; damping ratios of modes 1-{zeta.size}: "
            + ", ".join(f"{100 * z:.3g} %" for z in zeta))


def vehicle_from_params(p: Mapping[str, Any]) -> Vehicle:
    """The scanning vehicle described by validated parameters (``vehicle.*``)."""
    rear = Axle(unsprung_mass=p["vehicle.rear.unsprung_mass"],
                suspension_stiffness=p["vehicle.rear.suspension_stiffness"],
                damping_ratio=p["vehicle.rear.damping_ratio"], wheel_radius=p["vehicle.rear.wheel_radius"],
                tyre_stiffness=p["vehicle.rear.tyre_stiffness"],
                tyre_damping_ratio=p["vehicle.rear.tyre_damping_ratio"])
    return Vehicle(model=p["vehicle.model"], sprung_mass=p["vehicle.sprung_mass"],
                   unsprung_mass=p["vehicle.unsprung_mass"],
                   suspension_stiffness=p["vehicle.suspension_stiffness"],
                   damping_ratio=p["vehicle.damping_ratio"], wheel_radius=p["vehicle.wheel_radius"],
                   speed=p["vehicle.speed"], start_position=p["vehicle.start_position"],
                   contact_moment=p["vehicle.contact_moment"], tyre_stiffness=p["vehicle.tyre_stiffness"],
                   tyre_damping_ratio=p["vehicle.tyre_damping_ratio"], pitch_inertia=p["vehicle.pitch_inertia"],
                   axle_spacing=p["vehicle.axle_spacing"], front_axle_distance=p["vehicle.front_axle_distance"],
                   rear=rear)


def traffic_from_params(p: Mapping[str, Any], vehicle: Vehicle | None = None) -> tuple[Vehicle, ...]:
    """The traffic vehicles (``traffic.*``) behind or ahead of the scanning ``vehicle``
    (default :func:`vehicle_from_params`).  Vehicle i's front axle passes x = 0 at
    t_i = t_(i-1) + headway_i (t_0: the scanning vehicle's), so it starts at x = −v_i t_i.
    ``same``: the scanning vehicle scaled to the vehicle's mass (:meth:`Vehicle.scaled`);
    ``sprung_mass``: a point-contact sprung mass m with k = m (2π f)², ζ as given."""
    count = p["traffic.count"]
    if count == 0:
        return ()
    vehicle = vehicle_from_params(p) if vehicle is None else vehicle
    entry = -vehicle.start_position / vehicle.speed
    out = []
    f, zeta = p["traffic.body_frequency"], p["traffic.damping_ratio"]
    for headway, mass, speed in zip(_traffic_values(p, "traffic.headway"), _traffic_values(p, "traffic.mass"),
                                    _traffic_values(p, "traffic.speed")):
        entry += headway
        start = -speed * entry
        if p["traffic.model"] == "same":
            out.append(vehicle.scaled(mass, speed, start))
        else:
            out.append(Vehicle("sprung_mass", mass, 0.0, mass * (2.0 * math.pi * f) ** 2, zeta, 0.0, speed, start))
    return tuple(out)


def contact_count(p: Mapping[str, Any]) -> int:
    """Wheels on the road in the run: the scanning vehicle's and the traffic's."""
    own = 2 if p["vehicle.model"] in TWO_AXLE_MODELS else 1
    return own * (1 + (p["traffic.count"] if p["traffic.model"] == "same" else 0)) + \
        (p["traffic.count"] if p["traffic.model"] == "sprung_mass" else 0)


def road_from_params(p: Mapping[str, Any]) -> RoadProfile:
    """The road profile described by flat dotted parameters (as in the parameter file).

    ``road.profile`` selects the kind; only that kind's keys are needed:

    ============ ==================================================================
    'smooth'     (none)
    'sine'       road.sine_amplitude (m), road.sine_wavelength (m)
    'iso8608'    road.iso_class ('A'..'H'), road.seed (int), road.min_wavenumber and
                 road.max_wavenumber (cycles/m), road.harmonics (int)
    'file'       road.file (path of a CSV x, r in m), road.file_interpolation
                 ('linear' or 'cubic', default 'linear')
    ============ ==================================================================

    Raises :class:`~vbi_ros.params.ParameterError` (a ValueError) naming the parameter:
    an unknown profile, a missing key, a value the profile refuses, a bad CSV file.
    """
    kind = str(p.get("road.profile", "")).strip().lower()

    def need(key: str) -> Any:
        try:
            return p[key]
        except KeyError:
            raise ParameterError(key, None, "a value", f"missing; road.profile {kind!r} needs it") from None

    try:
        if kind == "smooth":
            return SmoothRoad()
        if kind == "sine":
            return SineRoad(need("road.sine_amplitude"), need("road.sine_wavelength"))
        if kind == "iso8608":
            return Iso8608Road(need("road.iso_class"), need("road.seed"),
                               need("road.min_wavenumber"), need("road.max_wavenumber"),
                               need("road.harmonics"))
        if kind == "file":
            path = need("road.file")
            try:
                return FileRoad(path, kind=str(p.get("road.file_interpolation", "linear")))
            except ValueError as exc:  # bad CSV content
                raise ParameterError("road.file", path, "a CSV of x, r in metres", str(exc)) from None
    except ParameterError:
        raise
    except ValueError as exc:  # a value the profile's constructor refuses
        raise ParameterError("road.profile", p.get("road.profile"), f"valid {kind} parameters",
                             str(exc)) from None
    raise ParameterError("road.profile", p.get("road.profile"),
                         "one of ['smooth', 'sine', 'iso8608', 'file']")


#: memory of a pass (bytes), measured with tracemalloc on the paper's bridge
#: (test_long_runs' probe: 20 s and 40 s passes; growth per internal step 238 B with the
#: FE bridge and a point contact on a smooth road, 398 B with the wheel on an ISO 8608
#: road, 675 B with the modal bridge's 16 modes and its tables, 222 B with its sines
#: evaluated in the step; about 100 B per sensor sample):
#: per internal step and contact the road input (x_c, r̄, r̄', r̄'', Δx) ...
MEMORY_PER_STEP_ROAD = 96
#: ... the wheel envelope's per-position arrays when the wheel has a radius ...
MEMORY_PER_STEP_ENVELOPE = 160
#: ... and, per DOF of the contact (4 for fe, every mode for modal), the contact tables
#: {N}, {N'}, {N''} and the DOF index ...
MEMORY_PER_CONTACT_DOF = 40
#: ... the per-sample output arrays of a whole pass (vbi-simulate) ...
MEMORY_PER_SAMPLE = 100
#: ... but without contact tables (on the compiled path the finite element bridge and the
#: undamaged modal one, their shapes evaluated in the step) the pass's peak is the run's,
#: not the set-up's: the kept
#: road input per step and contact (x_c, r̄, r̄', r̄'', Δx, the contact points, ...) and
#: per sample its values (the kernel's row and the output arrays; measured on the modal
#: bridge with one-axle vehicles: growth 378, 443 and 573 B per sample at 1, 2 and 4
#: sub-steps, smooth and ISO 8608 roads, point contact and wheel: 65 B per step + 313 B
#: for a sample's 34 values; held out from that fit: two_axle.yaml's 59 values, 909 B
#: measured at 2 sub-steps against 908 estimated; 20 modes, 45 m, 12 m/s, 3 sub-steps 492
#: against 526; 40 modes, 20 m, 8 m/s, 8 sub-steps 904 against 886; and the finite element
#: bridge once its shapes were evaluated in the step, not part of the fit: 573 against 598
#: at 4 sub-steps, 378 / 443 against 382 / 454 for the wheel on ISO 8608 at 1 / 2, 508
#: against 526 on a damaged mesh at 3, 492 against 598 with 160 elements at 4) ...
MEMORY_PER_STEP_NO_TABLES = 72
MEMORY_PER_OUTPUT_VALUE = 10
#: ... and what does not grow with the pass: road and wheel-envelope work blocks (up to
#: ~80 MiB measured for the wheel model on an ISO 8608 road), the bridge matrices
MEMORY_FIXED = 128 * 2**20


def _pass_samples(p: Mapping[str, Any]) -> int:
    """Sensor samples of one pass (as :class:`~vbi_ros.physics.vbi.VbiStepper` counts them)."""
    dt = p["solver.time_step"]
    if p["simulation.duration"] > 0:
        return int(round(p["simulation.duration"] / dt)) + 1
    span = p["vehicle.axle_spacing"] if p["vehicle.model"] in TWO_AXLE_MODELS else 0.0
    travel = max(p["bridge.length"] + span - p["vehicle.start_position"], 0.0)
    return int(math.floor(travel / p["vehicle.speed"] / dt + 1e-9)) + 1


def memory_per_step(p: Mapping[str, Any]) -> int:
    """Bytes per internal step: per wheel on the road (:func:`contact_count`: the scanning
    vehicle's and the traffic's), :data:`MEMORY_PER_STEP_ROAD` (+ :data:`MEMORY_PER_STEP_ENVELOPE`
    when the scanning vehicle's wheels have a radius) + :data:`MEMORY_PER_CONTACT_DOF` × the
    contact's DOFs (4 for ``fe``, every mode for ``modal``); where the pass makes no
    contact tables (:func:`contact_tables_made`), :data:`MEMORY_PER_STEP_NO_TABLES` per
    wheel."""
    if not contact_tables_made(p):
        return contact_count(p) * MEMORY_PER_STEP_NO_TABLES
    road = MEMORY_PER_STEP_ROAD + (MEMORY_PER_STEP_ENVELOPE if any(r > 0 for r in _wheel_radii(p)) else 0)
    width = resolved_modes(p) if p["bridge.model"] == "modal" else 4
    return contact_count(p) * (road + MEMORY_PER_CONTACT_DOF * width)


def contact_tables_made(p: Mapping[str, Any]) -> bool:
    """Whether a pass stores its contact shape tables (steps × contacts × contact DOFs):
    always, except on the compiled path (``solver.method`` fast, or auto with numba) for
    the finite element bridge (``Bridge.hermite_elements``: its Hermitian shapes) and the
    undamaged modal bridge (one stretch of constant EI, ``ModalBridge.sine_modes``: its
    sines), which the step evaluates itself (:meth:`vbi_ros.physics.vbi.VbiStepper._contact_tables`)."""
    if resolved_method(p["solver.method"]) != "fast":
        return True
    if p["bridge.model"] != "modal":
        return False
    zones = damage_zones(*(p[name] for name in DAMAGE_PARAMETERS))
    return len(rigidity_segments(p["bridge.length"], zones)) > 1


def memory_per_sample(p: Mapping[str, Any]) -> int:
    """Bytes per sensor sample: :data:`MEMORY_PER_SAMPLE`, or where the pass makes no
    contact tables (:func:`contact_tables_made`) :data:`MEMORY_PER_OUTPUT_VALUE` × the
    values a sample has: the kernel's row (:func:`vbi_ros.physics._fast.sample_columns`)
    and the output arrays (SAMPLE_FIELDS, AXLE_FIELDS per axle of a two-axle vehicle)."""
    if contact_tables_made(p):
        return MEMORY_PER_SAMPLE
    from .physics._fast import sample_columns
    from .physics.vbi import AXLE_FIELDS, SAMPLE_FIELDS

    scan = vehicle_from_params(p).dynamics(p["gravity"])
    axles = sum(1 for a in scan.axle_names if a)
    values = sample_columns(scan.n_dofs, scan.n_contacts) + len(SAMPLE_FIELDS) + axles * len(AXLE_FIELDS)
    return MEMORY_PER_OUTPUT_VALUE * values


def memory_estimate(p: Mapping[str, Any]) -> int:
    """Bytes a pass described by ``p`` needs: n_steps × :func:`memory_per_step` + n_samples
    × :func:`memory_per_sample` + :data:`MEMORY_FIXED`, n_steps = (n_samples - 1) ×
    ``solver.substeps``.  An upper estimate of the whole pass kept as arrays
    (``vbi-simulate``); the ``bridge_sim`` node streams the samples and needs a little less."""
    n = _pass_samples(p)
    return (n - 1) * p["solver.substeps"] * memory_per_step(p) + n * memory_per_sample(p) + MEMORY_FIXED


def available_memory() -> int | None:
    """Bytes this process can still allocate: MemAvailable (/proc/meminfo), lowered to
    the cgroup's limit minus its usage when one is set; None if unknown."""
    avail = None
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return None
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = int(Path("/sys/fs/cgroup/memory.current").read_text())
        if limit != "max":
            avail = min(avail, int(limit) - used)
    except (OSError, ValueError):
        pass
    return avail


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PiB"


def check_memory(p: Mapping[str, Any], available: int | None = None) -> None:
    """Refuse (ParameterError) a pass whose arrays would not fit in ``available`` bytes
    (default :func:`available_memory`), naming the parameter to change and its range."""
    need = memory_estimate(p)
    if need <= MEMORY_FIXED + 64 * 2**20:
        return
    if available is None:
        available = available_memory()
        if available is None:
            return
    if need <= available:
        return
    n = _pass_samples(p)
    sub = p["solver.substeps"]
    per_step, per_sample = memory_per_step(p), memory_per_sample(p)
    room = available - MEMORY_FIXED - n * per_sample
    why = (f"the pass needs about {_size(need)} of memory ({n:.3g} samples × {sub} sub-steps, "
           f"{per_step} B per sub-step + {per_sample} B per sample), more than the "
           f"{_size(max(available, 0))} available")
    max_sub = int(room // (per_step * max(n - 1, 1))) if room > 0 else 0
    if sub > 1 and max_sub >= 1:
        raise ParameterError("solver.substeps", sub, f"integer in [1, {max_sub}] with solver.time_step = "
                             f"{p['solver.time_step']:g} s", why)
    seconds = (n - 1) * p["solver.time_step"]
    per_second = (sub * per_step + per_sample)
    dt_min = seconds * per_second / max(available - MEMORY_FIXED, 1)
    raise ParameterError("solver.time_step", p["solver.time_step"],
                         f"double >= {dt_min:.3g} s with solver.substeps = {sub} (or a shorter pass)", why)


def stepper_from_params(p: Mapping[str, Any], **kwargs):
    """The :class:`~vbi_ros.physics.vbi.VbiStepper` described by validated parameters;
    a pass too big for the memory available is refused first (:func:`check_memory`)."""
    from .physics.vbi import VbiStepper

    check_memory(p)
    bridge, vehicle, road = bridge_from_params(p), vehicle_from_params(p), road_from_params(p)
    traffic = traffic_from_params(p, vehicle)
    kwargs.setdefault("method", p.get("solver.method", "auto"))
    return VbiStepper(bridge, vehicle, road, time_step=p["solver.time_step"], substeps=p["solver.substeps"],
                      gravity=p["gravity"], duration=p["simulation.duration"],
                      sensor_sampling=p["imu.sampling"], traffic=traffic, **kwargs)
