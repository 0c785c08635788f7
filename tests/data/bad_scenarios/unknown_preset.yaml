# expect: preset: unknown preset 'paper_v2' (choose from paper, paper_text)
preset: paper_v2
