"""The colour plan: its model (:mod:`.model`) and the stage that makes it (:mod:`.planner`)."""
