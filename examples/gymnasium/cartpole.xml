<controller epochs='200'>
  <!-- CartPole-v1 (Gymnasium): 4 observations (velocities normalised by running statistics),
       2 actions by argmax; solved at a mean of 475 over a 100-episode champion test. -->
  <gymnasiumsystem env='CartPole-v1'
                   episodes='5'
                   testepisodes='100'
                   stopifoptimal='true'/>
  <senmp configs='24'
         offsetradius='0'
         offsetsigma='0.050'
         normalizephase='true'
         normalizefeedback='false'
         normalizetau='false'
         resetactionpotential='true'
         locksigma='false'
         seed='1'>
    <neuralnetwork format='1' biasnodes='1'>
      <layer id='0' size='4' type='input' function='linear' time='0'/>
      <layer id='1' size='4' function='tanh' time='2'/>
      <layer id='2' size='2' type='output' function='tanh' time='4'/>
      <connection from='0' to='1,2' function='forward,recurrent' time='1,5'/>
      <connection from='1' to='2' function='forward,recurrent' time='3,5'/>
      <connection from='1' to='1' function='recurrent' time='5'/>
      <interval id='forward' begin='0' end='4'/>
      <interval id='recurrent' begin='5' end='5'/>
    </neuralnetwork>
  </senmp>
</controller>
