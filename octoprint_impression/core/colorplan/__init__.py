"""The colour plan: its model (:mod:`.model`), the stage that makes it (:mod:`.planner`) and its picture (:mod:`.picture`)."""
