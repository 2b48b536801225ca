"""The IMAGINE language: vocabulary, goals, train/test split, descriptions of outcomes and goal imagination.

Pure Python (no numpy): the single source of truth for every word and rule of the Playground language.
"""
