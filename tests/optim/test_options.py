import inspect

from stormbo.optim import OPTIMIZERS
from stormbo.optim.options import docstring_args, optimizer_options


def test_the_args_section_gives_each_name_its_first_sentence_in_plain_text():
    doc = """One line.

    Args:
        n_init: Size of the design, in ``[2, budget]`` (see :func:`~stormbo.optim.bo.default_n_init`.
            or not). The rest.
        num_restarts, raw_samples: Of the acquisition's optimization.
        **kwargs: As for :class:`Optimizer`.

    Returns:
        Nothing: this is not an argument.
    """
    assert docstring_args(doc) == {"n_init": "Size of the design, in [2, budget] (see default_n_init. or not).",
                                   "num_restarts": "Of the acquisition's optimization.",
                                   "raw_samples": "Of the acquisition's optimization."}
    assert docstring_args("No sections.") == {}


def test_the_options_are_the_typed_keywords_of_the_class_but_the_fixed_and_the_runs():
    for name, factory in OPTIMIZERS.items():
        cls = factory.load()
        # the oracle: the signature read here, its annotations as the strings the modules write
        expected = [p.name for p in list(inspect.signature(cls.__init__).parameters.values())[4:]
                    if p.kind is p.KEYWORD_ONLY or p.kind is p.POSITIONAL_OR_KEYWORD
                    if str(p.annotation).replace(" | None", "") in ("int", "float", "str", "bool")
                    and p.name not in factory.fixed]
        options = optimizer_options(name)
        names = [o.name for o in options]
        assert names[:len(expected)] == expected, name  # the class's own, then those its **kwargs pass on
        bases = {p for k in cls.__mro__[1:] if "__init__" in vars(k) for p in inspect.signature(k.__init__).parameters}
        assert set(names[len(expected):]) <= bases, name
        assert all(o.help for o in options), name  # each documented in its Args
    assert "preset" not in [o.name for o in optimizer_options("ga-paper")]  # fixed by the registry
    bo = {o.name: o for o in optimizer_options("bo")}
    assert {"model_options", "out", "initial_X"}.isdisjoint(bo)  # a dict; the run's keywords
    assert (bo["composite"].type, bo["composite"].default, bo["n_init"].type, bo["q"].default) == (bool, None, int, 1)
    assert bo["n_init"].flag == "--n-init"


def test_keywords_a_class_passes_on_to_its_base_are_options_too():
    # TPE's and SMAC's __init__ name their own keywords and pass **kwargs on to Peer's, whose q they take
    for name in ("tpe", "smac", "hebo"):
        q = {o.name: o for o in optimizer_options(name)}.get("q")
        assert q is not None and q.default == 1 and q.help.startswith("Decisions asked"), name
    assert "out" not in {o.name for o in optimizer_options("tpe")}  # the run's own keywords stay out
