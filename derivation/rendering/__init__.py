"""The verification typeset: a small document model, formulas and prose, as HTML and Markdown."""
