"""The actuator's structural model: its faults, sensors, unknown load and where each fault
enters, as the toolbox reads them."""
import numpy as np
import pytest

fdt = pytest.importorskip("faultdiagnosistoolbox")

from datasets.plant import load_plant  # noqa: E402
from datasets.structure_model import (EQUATIONS, FAULTS, LOAD, PARAMETERS,  # noqa: E402
                                      SENSOR_CANDIDATES, build_model, parameter_values)


@pytest.fixture(scope="module")
def model():
    return build_model()


def test_model_has_the_seven_faults_in_label_order_and_three_sensors(model):
    assert list(model.f) == ["external_1", "external_2", "internal", "bias_p1", "bias_p2",
                             "bias_x", "supply_drop"]
    assert list(model.z) == ["u", "y_x", "y_p1", "y_p2"]
    assert model.nf() == 7 and model.nz() == 4


def test_each_fault_enters_the_one_equation_the_docstring_names(model):
    F = np.asarray(model.F)
    assert (F.sum(axis=0) == 1).all()  # the toolbox needs each fault in exactly one relation
    where = {f: EQUATIONS[int(np.flatnonzero(F[:, j])[0])] for j, f in enumerate(FAULTS)}
    assert where == {"external_1": "e_p1", "external_2": "e_p2", "internal": "e_qi",
                     "bias_p1": "y_p1", "bias_p2": "y_p2", "bias_x": "y_x",
                     "supply_drop": "e_ps"}


def test_supply_pressure_enters_both_valve_flows_and_the_internal_leak_both_chambers(model):
    def rows(var):
        return {EQUATIONS[i] for i in np.flatnonzero(np.asarray(model.X)[:, model.x.index(var)])}

    assert rows("ps") == {"e_ps", "e_q1", "e_q2"}
    assert rows("q_i") == {"e_qi", "e_p1", "e_p2"}


def test_load_force_is_an_unknown_input_without_an_equation_of_its_own(model):
    X = np.asarray(model.X)
    assert LOAD in model.x and LOAD not in model.z
    rows = {EQUATIONS[i] for i in np.flatnonzero(X[:, model.x.index(LOAD)])}
    assert rows == {"e_ram", "e_fric"}


def test_every_fault_is_detectable_with_the_three_sensors(model):
    detectable, not_detectable = model.DetectabilityAnalysis()
    assert not_detectable == [] and sorted(detectable) == sorted(FAULTS)
    assert model.Redundancy() == 2  # the two chamber pressure equations; the ram's holds the load


def test_sensor_candidates_are_unknowns_of_the_model(model):
    assert set(SENSOR_CANDIDATES) <= set(model.x)
    assert sorted(model.x[i] for i in model.P) == sorted(SENSOR_CANDIDATES)


def test_parameter_values_are_the_plants_in_si():
    plant = load_plant("paper_stable")
    values = parameter_values(plant)
    assert set(values) == set(PARAMETERS)
    assert values["K_v"] == pytest.approx(plant.cd * plant.w_m * np.sqrt(2 / plant.rho_kgpm3))
    assert values["p_s0"] == plant.ps_pa and values["omega_n"] == plant.wn_radps


def test_one_valve_mode_feeds_the_supply_pressure_to_one_chamber_only():
    X_ext = np.asarray(build_model(valve="extend").X)
    X_ret = np.asarray(build_model(valve="retract").X)
    ps = list(build_model().x).index("ps")
    assert {EQUATIONS[i] for i in np.flatnonzero(X_ext[:, ps])} == {"e_ps", "e_q1"}
    assert {EQUATIONS[i] for i in np.flatnonzero(X_ret[:, ps])} == {"e_ps", "e_q2"}


def test_a_held_ram_leaves_friction_and_load_in_the_ram_relation_alone():
    model = build_model(friction="stuck")
    X = np.asarray(model.X)
    fric = {EQUATIONS[i] for i in np.flatnonzero(X[:, model.x.index("F_fric")])}
    assert fric == {"e_ram"} and model.IsUnderdetermined()
    assert not build_model(friction="slipping").IsUnderdetermined()


def test_an_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="valve='open'"):
        build_model(valve="open")
