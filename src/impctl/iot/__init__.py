"""Intermittent output tracking for linear non-minimum-phase SISO systems (Chapter 8).

Modules: :mod:`~impctl.iot.discrete_equivalent` (Eq. (8.7)), :mod:`~impctl.iot.zero_shift`
(Eqs. (8.13)–(8.24), Theorem 8.3.1, Sec. 8.3.3), :mod:`~impctl.iot.search` (Remarks 8.3.1,
8.4.3), :mod:`~impctl.iot.stabilise` (Remark 8.4.2), :mod:`~impctl.iot.normal_form`
(Eqs. (8.25)–(8.29), (8.35)), :mod:`~impctl.iot.tracking` (Eqs. (8.32), (8.44)–(8.49)),
:mod:`~impctl.iot.reference` (Eqs. (8.51), (8.55)), :mod:`~impctl.iot.switched_input`
(Eq. (8.2)), :mod:`~impctl.iot.compare` (ZOH sampling zeros, ref. [142]).
"""

from typing import TYPE_CHECKING

from impctl._lazy import lazy_names

# Public names are imported on first use (PEP 562): the command line's --help stays fast.
_LAZY = {
    "ZohComparison": "impctl.iot.compare",
    "compare_zoh_de": "impctl.iot.compare",
    "euler_frobenius_zeros": "impctl.iot.compare",
    "zoh_zeros": "impctl.iot.compare",
    "DiscreteEquivalent": "impctl.iot.discrete_equivalent",
    "de_input_matrix": "impctl.iot.discrete_equivalent",
    "discrete_equivalent": "impctl.iot.discrete_equivalent",
    "discrete_equivalent_tf": "impctl.iot.discrete_equivalent",
    "switching_gain": "impctl.iot.discrete_equivalent",
    "transfer_function": "impctl.iot.discrete_equivalent",
    "NormalForm": "impctl.iot.normal_form",
    "normal_form": "impctl.iot.normal_form",
    "normal_form_transform": "impctl.iot.normal_form",
    "SaturatedExponential": "impctl.iot.reference",
    "ScaledArctan": "impctl.iot.reference",
    "SwitchingSearch": "impctl.iot.search",
    "averaging_error_factor": "impctl.iot.search",
    "search_switching_parameters": "impctl.iot.search",
    "is_stabilisable": "impctl.iot.stabilise",
    "pole_placement_gain": "impctl.iot.stabilise",
    "piecewise_constant_response": "impctl.iot.switched_input",
    "switched_input": "impctl.iot.switched_input",
    "IOTDesign": "impctl.iot.tracking",
    "IOTSimulation": "impctl.iot.tracking",
    "design_iot": "impctl.iot.tracking",
    "mp_tracking_control": "impctl.iot.tracking",
    "simulate_iot": "impctl.iot.tracking",
    "SecondOrderConditions": "impctl.iot.zero_shift",
    "de_transfer_function_repeated": "impctl.iot.zero_shift",
    "de_zero_polynomial": "impctl.iot.zero_shift",
    "de_zero_polynomial_expanded": "impctl.iot.zero_shift",
    "distinct_pole_residues": "impctl.iot.zero_shift",
    "second_order_conditions": "impctl.iot.zero_shift",
}

if TYPE_CHECKING:  # pragma: no cover
    from impctl.iot.compare import ZohComparison, compare_zoh_de, euler_frobenius_zeros, zoh_zeros
    from impctl.iot.discrete_equivalent import (
        DiscreteEquivalent,
        de_input_matrix,
        discrete_equivalent,
        discrete_equivalent_tf,
        switching_gain,
        transfer_function,
    )
    from impctl.iot.normal_form import NormalForm, normal_form, normal_form_transform
    from impctl.iot.reference import SaturatedExponential, ScaledArctan
    from impctl.iot.search import (
        SwitchingSearch,
        averaging_error_factor,
        search_switching_parameters,
    )
    from impctl.iot.stabilise import is_stabilisable, pole_placement_gain
    from impctl.iot.switched_input import piecewise_constant_response, switched_input
    from impctl.iot.tracking import (
        IOTDesign,
        IOTSimulation,
        design_iot,
        mp_tracking_control,
        simulate_iot,
    )
    from impctl.iot.zero_shift import (
        SecondOrderConditions,
        de_transfer_function_repeated,
        de_zero_polynomial,
        de_zero_polynomial_expanded,
        distinct_pole_residues,
        second_order_conditions,
    )


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)


__all__ = [
    "DiscreteEquivalent",
    "IOTDesign",
    "IOTSimulation",
    "NormalForm",
    "SaturatedExponential",
    "ScaledArctan",
    "SecondOrderConditions",
    "SwitchingSearch",
    "ZohComparison",
    "averaging_error_factor",
    "compare_zoh_de",
    "de_input_matrix",
    "de_transfer_function_repeated",
    "de_zero_polynomial",
    "de_zero_polynomial_expanded",
    "design_iot",
    "discrete_equivalent",
    "discrete_equivalent_tf",
    "distinct_pole_residues",
    "euler_frobenius_zeros",
    "is_stabilisable",
    "mp_tracking_control",
    "normal_form",
    "normal_form_transform",
    "piecewise_constant_response",
    "pole_placement_gain",
    "search_switching_parameters",
    "second_order_conditions",
    "simulate_iot",
    "switched_input",
    "switching_gain",
    "transfer_function",
    "zoh_zeros",
]
