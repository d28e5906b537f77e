"""The authors' code's conventions where it departs from the paper, as switches.

The paper's rules are the default; each ``reference_code`` value reproduces
one choice of the authors' car script (``car_like/MT_LQR_2.py``) so its effect
can be measured alone (docs/results/reference-code.md):

- ``gain_linearization``: the LQR's A_t, B_t are the step's Jacobians at
  (xbar_t, ubar_t) (``paper``) or at (xbar_{t+1}, ubar_t) (``reference_code``,
  an index shift in the script's gain recursion).
- ``cost_pairing``: J = sum_{t<T} c(x_t, u_t) + c_T(x_T) (``paper``) or
  J = sum_{t<T} c(x_{t+1}, u_t) + (x_T - g)' W^x_f (x_T - g) (``reference_code``:
  each control with the state it leads to, x_0 left out, x_T's state cost
  counted with W^x + W^x_f). The planner's objective follows (it differs from
  the paper's by the constant c(x_0, 0) and the terminal weight W^x + W^x_f).

- ``nominal_reuse``: every run starts from the nominal (``paper``), or from
  the plan the previous run of the same algorithm left (``reference_code``:
  the script writes its replans into the nominal's arrays in place). That is a
  property of a sequence of runs, not of one run: core/nominal_reuse.py says
  what is reused, montecarlo/sequential.py runs the sequence, and a sweep of
  independent runs refuses it.
"""


from dataclasses import dataclass

import numpy as np

#: The two values of the rule switches.
CONVENTIONS = ("paper", "reference_code")


@dataclass
class ConventionsSpec:
    """The scenario file's ``conventions:`` section (every field optional)."""

    #: ``paper``: the LQR at (xbar_t, ubar_t); ``reference_code``: at (xbar_{t+1}, ubar_t).
    gain_linearization: str = "paper"
    #: ``paper``: J = sum c(x_t, u_t) + c_T(x_T); ``reference_code``: over (u_t, x_{t+1})
    #: pairs, x_0 left out.
    cost_pairing: str = "paper"
    #: ``paper``: every run from the nominal; ``reference_code``: T-LQR2 runs chained, each
    #: from the plan the previous run left (core/nominal_reuse.py; sequential runs only).
    nominal_reuse: str = "paper"

#: The switches, in the order pages name them.
SWITCHES = ("gain_linearization", "cost_pairing", "nominal_reuse")


def check_conventions(spec: ConventionsSpec) -> None:
    """Raise ValueError naming the field unless every switch has an allowed value."""
    for name in SWITCHES:
        value = getattr(spec, name)
        if value not in CONVENTIONS:
            raise ValueError(f"conventions.{name}: {value!r} not in {CONVENTIONS}")


def linearization_index(spec: ConventionsSpec, t: int) -> int:
    """The plan state index the LQR linearizes step t at: t, or t + 1 (reference code)."""
    return t + 1 if spec.gain_linearization == "reference_code" else t


def terminal_weight(spec: ConventionsSpec, state_weight: np.ndarray,
                    terminal: np.ndarray) -> np.ndarray:
    """W^x_f, or W^x + W^x_f when x_T's state cost is paired with u_{T-1}."""
    return terminal + state_weight if spec.cost_pairing == "reference_code" else terminal


def excludes_initial_state(spec: ConventionsSpec) -> bool:
    """Whether J leaves x_0's state cost out (the reference code's pairing)."""
    return spec.cost_pairing == "reference_code"


def describe(spec: ConventionsSpec) -> str:
    """One line for pages: which conventions a run used."""
    pairing = ("J over (u_t, x_{t+1}) pairs, x_0 left out" if excludes_initial_state(spec)
               else "J = sum_{t<T} c(x_t, u_t) + c_T(x_T)")
    linearization = ("LQR linearized at (xbar_{t+1}, ubar_t)"
                     if spec.gain_linearization == "reference_code"
                     else "LQR linearized at (xbar_t, ubar_t)")
    reuse = ("; T-LQR2 runs chained, each from the plan the previous run left"
             if spec.nominal_reuse == "reference_code" else "")
    return f"{pairing}; {linearization}{reuse}"
