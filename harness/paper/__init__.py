"""The paper's reproduction: the runs of ``make paper`` (:mod:`.pipeline`), the paper's
figures (:mod:`.figures`), the report (:mod:`.report`) and its studies section
(:mod:`.study_report`)."""
