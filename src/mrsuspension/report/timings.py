"""The run-time table that ends the ``reproduce`` report (plain Markdown from the step times)."""
from __future__ import annotations

__all__ = ["timings_markdown"]


def timings_markdown(compute_s: dict, loaded=(), *, total_s: float, kernel: tuple | None = None,
                     beside=(), bound_nlp_s: float | None = None) -> str:
    """One row per section: its wall time [s] and whether it was computed or loaded.

    ``compute_s`` maps a section's label to the wall time it took when it was
    computed (:attr:`mrsuspension.experiments.resume.StepStore.compute_s`);
    sections in ``loaded`` were finished by an earlier identical run and only
    loaded now (their time is the original one). ``kernel``: ``(seconds,
    message)`` of the compiled kernel's first call in a process of its own
    (:func:`mrsuspension.simulate.kernel.warmup`: the JIT compile on a first
    run, else the load from the disk cache), its own row. Sections in
    ``beside`` ran in a background process beside the others
    (:mod:`mrsuspension.experiments.background`): their time overlaps the
    rest, so the sum of the sections exceeds the command's wall time.
    ``bound_nlp_s``: the time of the clairvoyant bound's NLP compiled into its
    disk cache in the background process beside the kernel's compile (the
    bound's own row then only loads it), its own row.
    """
    loaded, beside = set(loaded), set(beside)
    lines = ["## Run times", "",
             "| section | wall time [s] | this run |", "|---|---:|---|"]
    if kernel is not None:
        seconds, message = kernel
        lines.append(f"| compiled kernel (one variant for every section) | {seconds:.1f} | {message}; "
                     "in a process of its own, while the background process computed the LMI criteria"
                     + (" and compiled the bound's NLP" if bound_nlp_s is not None else "") + " |")
    if bound_nlp_s is not None:
        lines.append(f"| clairvoyant bound's NLP, compiled into its disk cache | {bound_nlp_s:.1f} | "
                     "in the background process, beside the kernel's compile (the bound then loads it) |")
    for label, s in compute_s.items():
        how = "loaded (time of the earlier run)" if label in loaded else "computed"
        if label in beside and label not in loaded:
            how += " in a background process, beside the other sections"
        lines.append(f"| {label} | {s:.1f} | {how} |")
    computed = sum(s for label, s in compute_s.items() if label not in loaded)
    lines += [f"| sections computed in this run, sum | {computed:.1f} | |",
              f"| whole command, start-up and report writing included | {total_s:.1f} | |", ""]
    return "\n".join(lines)
