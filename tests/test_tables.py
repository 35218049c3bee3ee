"""The package's one Markdown table helper (hexapod_gym._tables, on tabulate)."""

from hexapod_gym._tables import markdown_table


def test_table_pads_escapes_and_keeps_cells_as_given():
    text = markdown_table(["what", "max |Δz| [mm]", "n"], [["a", "1.50", 3], ["longer name", None]])
    lines = text.splitlines()
    assert len(lines) == 4 and not text.endswith("\n")
    assert all(line.startswith("| ") and line.endswith(" |") for line in lines[::2] + lines[3:])
    assert set(lines[1]) <= {"|", "-"}  # the rule, no alignment colons
    assert len({len(line) for line in lines}) == 1  # padded to one width
    squeezed = [" ".join(line.split()) for line in lines]
    assert squeezed[0] == "| what | max \\|Δz\\| [mm] | n |"  # an inner | is escaped
    assert squeezed[2] == "| a | 1.50 | 3 |"  # "1.50" is not re-parsed as 1.5
    assert squeezed[3] == "| longer name | | |"  # None and a short row: empty cells


def test_table_without_rows_and_right_alignment():
    assert markdown_table(["a", "b"], []).splitlines()[0].split() == ["|", "a", "|", "b", "|"]
    text = markdown_table(["x", "value"], [["a", "1"], ["b", "100"]], align=("left", "right"))
    assert text.splitlines()[2].endswith("     1 |")
