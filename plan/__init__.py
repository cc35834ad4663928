"""Planning stage: scenarios, the contact-state graph, ranked contact paths, MPPI in SAPIEN and
grasp completion (paper Sections 4.1 and 4.2)."""
